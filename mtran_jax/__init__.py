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
    "Morphology": "robot.morphology",
    "load": "robot.morphology",
    "preset_names": "robot.morphology",
    "build_model": "robot.mjcf",
    "build_xml": "robot.mjcf",
    "Result": "run.runner",
    "evolve": "run.runner",
}
_MODULES = {"runs": "run.runs"}  # ``from mtran_jax import runs``: ``runs.load(DIR)``

__all__ = ["ConfigurationError", "MtranError", *_LAZY, *_MODULES]
__version__ = "0.1.0"


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    if name in _MODULES:
        return importlib.import_module(f".{_MODULES[name]}", __name__)
    raise AttributeError(f"module 'mtran_jax' has no attribute {name!r}")
