"""Memory a population needs, estimated before anything is allocated, against what the host has."""

from __future__ import annotations

import os

from ..errors import MtranError
from ..settings import Typed


def host_bytes_per_individual(num: int, cfg: Typed) -> int:
    """The cpu backend's float64 arrays per individual (state before and after each physics step of
    a control step, sensors, the COM path) and the controller's, for a structure of ``num`` CPGs."""
    nq, nv = 7 + num, 6 + num  # a free root plus one hinge per CPG (rigid connections add no dof)
    nstate, nsens = 1 + nq + nv, 3 + num
    n_sub, n_ctrl = cfg.substeps, cfg.control_steps
    return 8 * (nstate * (2 + n_sub) + n_sub * nsens + 2 * (n_ctrl + 1)) + 4 * (num * num + 12 * num)


def physical_bytes() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _episode_fits(what: str, need: int, seconds: float) -> None:
    """Refuse ``what`` (one episode of ``seconds``) when its ``need`` bytes would not fit in this machine."""
    have = physical_bytes()
    if have is not None and need > 0.8 * have:
        raise MtranError(
            f"setting episode.seconds: {what} of {seconds:g} s needs about {need / 2**30:,.1f} GiB of memory, "
            f"this machine has {have / 2**30:,.1f} GiB: lower episode.seconds"
        )


def check(num: int, cfg: Typed, runs: int, optimizer: str = "ga") -> None:
    """Refuse a population whose host arrays would not fit in this machine's memory (the estimate
    and the memory in the message)."""
    key, pop = cfg.population(optimizer)
    check_batch(num, cfg, pop * runs, f"setting {key}", f"lower {key} (or the number of seeds)")


def check_batch(num: int, cfg: Typed, n: int, what: str, fix: str) -> None:
    """Refuse ``n`` episodes of ``num`` CPGs at once where their host arrays would not fit; ``what``
    names the input that asked for them, ``fix`` says what to change."""
    one, have = host_bytes_per_individual(num, cfg), physical_bytes()
    need = n * one
    if have is not None and need > 0.8 * have:
        _episode_fits("one episode", one, cfg.episode.seconds)  # one alone too long: not the population
        raise MtranError(
            f"{what}: {n:,} individuals need about {need / 2**30:,.1f} GiB of memory, "
            f"this machine has {have / 2**30:,.1f} GiB: {fix}"
        )


def check_recording(n_ctrl: int, per_step: int, seconds: float) -> None:
    """Refuse to record an episode whose ``per_step`` float64 samples per control step would not fit."""
    _episode_fits("recording one episode", 8 * per_step * (n_ctrl + 1), seconds)


def device_bytes() -> int | None:
    """The first local accelerator's memory for arrays (None on a CPU, whose arrays are host memory)."""
    import jax

    dev = jax.local_devices()[0]
    if dev.platform == "cpu":
        return None
    stats = dev.memory_stats() or {}
    return stats.get("bytes_limit")


def check_device(mjm, cfg: Typed, runs: int, optimizer: str, backend: str) -> None:
    """Refuse a batch whose MJX state would not fit in the GPU's memory: twice the bytes of one world's
    MJX data per individual, above the peaks of both mjx and warp (docs/benchmarks.md)."""
    have = device_bytes()
    if have is None:
        return
    import jax
    import numpy as np
    from mujoco import mjx

    per = sum(np.asarray(x).nbytes for x in jax.tree.leaves(mjx.make_data(mjm)) if hasattr(x, "nbytes"))
    key, pop = cfg.population(optimizer)
    replicas = cfg.fitness.replicas
    n = pop * runs * replicas
    if 2 * per * n > 0.9 * have:
        also = " or fitness.replicas" if replicas > 1 else ""
        raise MtranError(
            f"setting {key}: {n:,} episodes need about {2 * per * n / 2**30:,.1f} GiB of device memory on the "
            f"{backend} backend, the device has {have / 2**30:,.1f} GiB: lower {key} (or the number of seeds{also})"
        )
