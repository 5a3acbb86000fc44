"""What a physics backend is (``Backend``) and the one place that makes one by name.

Every backend follows the episode rules of ``model.episode``, so the three simulate the same episode.
"""

from __future__ import annotations

from typing import Protocol

from ..errors import MtranError
from ..model.fitness import Metrics
from ..model.genome import Genome
from .worlds import World


class Backend(Protocol):
    """A batch of genomes in, their metrics out.

    ``traced``: whether ``evaluate`` may be traced inside ``jax.jit`` (mjx, warp: the generation is one
    program; cpu: it runs on the host between two jitted halves). A traced backend also has
    ``evaluate_with_overflow(genomes, worlds=None) -> (Metrics, count)``, the count of individuals whose
    simulation dropped contacts or constraint rows (warp's fixed pools)."""

    name: str
    traced: bool

    def evaluate(self, genomes: Genome, worlds: World | None = None) -> Metrics:
        """Metrics over any leading batch shape; ``worlds``: one perturbed world per genome (None: nominal)."""

    def record(self, genome: Genome):
        """(Metrics, ``sim.simulate.Trajectory``) of one individual, sampled every control step."""

    def close(self) -> None:
        """Free the backend's threads and buffers."""


def local_devices(count: int = 0, asked_by: str = "setting run.devices") -> list:
    """The first ``count`` devices of this process (0: all); more than it has is refused (the error
    names ``asked_by``), never cut silently to what there is."""
    import jax

    local = jax.local_devices()
    if count > len(local):
        raise MtranError(
            f"{asked_by}: {count} devices asked, this host has {len(local)} ({local[0].platform}); 0 takes all of them"
        )
    return local[: count or len(local)]


def make(name: str, mjm, ep, devices=None, sizes=None) -> Backend:
    """The backend object ``name`` (cpu, mjx or warp) for a model and its episode. ``devices``: the
    devices the mjx and warp backends shard the population over (default: all local ones)."""
    if name == "cpu":
        from .cpu import CpuBackend

        return CpuBackend(mjm, ep)
    if name in ("mjx", "warp"):
        from .mjx import MjxBackend

        return MjxBackend(mjm, ep, devices, impl="jax" if name == "mjx" else "warp", sizes=sizes)
    raise MtranError(f"backend {name!r}: not one of cpu, mjx, warp")
