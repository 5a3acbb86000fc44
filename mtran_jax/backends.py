"""The physics backends' names and the rule ``auto`` follows (the objects: ``sim.backend``).

| name | physics | where | repeatable |
|---|---|---|---|
| ``cpu`` | MuJoCo C, float64, ``mujoco.rollout`` on all cores | CPU | bitwise |
| ``mjx`` | MJX's jax implementation, float32 | GPU (or CPU, slowly) | bitwise with XLA's deterministic ops |
| ``warp`` | MJX's warp implementation (MuJoCo Warp kernels), float32 | GPU (or CPU, slowly) | not bitwise (atomics) |

``auto`` picks warp on a GPU where warp-lang imports, else mjx on a GPU, else cpu; with
``deterministic`` it picks mjx on a GPU and cpu on a CPU.
"""

from __future__ import annotations

import importlib.util

from .errors import MtranError

NAMES = ("cpu", "mjx", "warp")
WARP_NOT_REPEATABLE = "--backend warp is not bitwise repeatable (Warp sums with atomics): drop --deterministic"
CHOICES = ("auto", *NAMES)


def warp_available() -> bool:
    return importlib.util.find_spec("warp") is not None


def pick(name: str, deterministic: bool = False, gpu: bool | None = None) -> str:
    """The backend ``name`` resolves to (``auto`` by the host); a non-repeatable choice under
    ``deterministic`` is refused."""
    if name not in CHOICES:
        raise MtranError(f"backend {name!r}: not one of {', '.join(CHOICES)}")
    if name == "warp" and deterministic:
        raise MtranError(WARP_NOT_REPEATABLE)
    if name == "warp" and not warp_available():
        raise MtranError('--backend warp needs warp-lang: pip install -e ".[warp]"')
    if name != "auto":
        return name
    if gpu is None:
        import jax

        gpu = jax.default_backend() == "gpu"
    if not gpu:
        return "cpu"
    return "mjx" if deterministic or not warp_available() else "warp"
