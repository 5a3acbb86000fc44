"""mtran_jax: automatic locomotion design for M-TRAN II modular robots (Kamimura et al. 2005)."""

from . import _env  # noqa: F401  (sets XLA_FLAGS / MUJOCO_GL before jax and mujoco load)
from .errors import ConfigurationError, MtranError
from .mjcf import build_model, build_xml
from .morphology import Morphology, load, preset_names
from .runner import Result, evolve

__all__ = [
    "ConfigurationError",
    "Morphology",
    "MtranError",
    "Result",
    "build_model",
    "build_xml",
    "evolve",
    "load",
    "preset_names",
]
__version__ = "0.1.0"
