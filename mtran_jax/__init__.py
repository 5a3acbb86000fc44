"""mtran_jax: automatic locomotion design for M-TRAN II modular robots (Kamimura et al. 2005).

The names below load on first use, so that ``mtran`` installs its signal handler and decides XLA's
flags before JAX, XLA and MuJoCo load.
"""

from . import _startup

_startup.guard()  # started as `mtran`: a signal during the imports below is one line, not a traceback

import importlib  # noqa: E402

from . import _env  # noqa: E402, F401  (sets XLA_FLAGS / MUJOCO_GL before jax and mujoco load)
from .errors import ConfigurationError, MtranError  # noqa: E402

_LAZY = {
    "Morphology": "morphology",
    "load": "morphology",
    "preset_names": "morphology",
    "build_model": "mjcf",
    "build_xml": "mjcf",
    "Result": "runner",
    "evolve": "runner",
}

__all__ = ["ConfigurationError", "MtranError", *_LAZY]
__version__ = "0.1.0"


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'mtran_jax' has no attribute {name!r}")
