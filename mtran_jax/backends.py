"""The physics backends behind one interface, chosen by name.

Every backend object has ``name``, ``traced`` (whether ``evaluate`` may be traced inside
``jax.jit``), ``evaluate(genomes) -> Metrics`` over any leading batch shape, ``record(genome) ->
(Metrics, Trajectory)`` and ``close()``. All follow the episode rules of ``episode``.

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


def make(name: str, mjm, ep, devices=None, sizes=None):
    """The backend object ``name`` (cpu, mjx or warp) for a model and its episode. ``devices``: the
    devices the mjx and warp backends shard the population over (default: all local ones)."""
    if name == "cpu":
        from .cpu_backend import CpuBackend

        return CpuBackend(mjm, ep)
    if name in ("mjx", "warp"):
        from .rollout import MjxBackend

        return MjxBackend(mjm, ep, devices, impl="jax" if name == "mjx" else "warp", sizes=sizes)
    raise MtranError(f"backend {name!r}: not one of {', '.join(NAMES)}")
