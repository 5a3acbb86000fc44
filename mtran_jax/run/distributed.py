"""Several processes (hosts) in one run, with ``jax.distributed``: no cluster code of our own.

Every process runs the same program: the same GA bookkeeping on the same seeds (replicated), and
the population axis of the evaluation sharded over the devices of all processes (one global
``Mesh``); XLA gathers the fitnesses for selection. Process 0 writes the run folder; orbax
coordinates the checkpoint writes of all processes (a folder every host can reach).

The coordinator comes from the options, else from ``JAX_COORDINATOR_ADDRESS``,
``JAX_NUM_PROCESSES`` and ``JAX_PROCESS_ID``, else from JAX's own cluster detection (Slurm,
Open MPI, Cloud TPU).
"""

from __future__ import annotations

import os

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from ..errors import MtranError

ENV = ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID")


def requested(coordinator: str | None = None) -> bool:
    """Whether this process is asked to join a multi-process run."""
    return coordinator is not None or any(k in os.environ for k in ENV)


def initialize(coordinator: str | None = None, num_processes: int | None = None, process_id: int | None = None):
    """``jax.distributed.initialize`` from the options or the environment (names in ``ENV``)."""
    env = os.environ
    coordinator = coordinator or env.get("JAX_COORDINATOR_ADDRESS")
    try:
        num_processes = num_processes if num_processes is not None else _int(env.get("JAX_NUM_PROCESSES"))
        process_id = process_id if process_id is not None else _int(env.get("JAX_PROCESS_ID"))
    except ValueError as e:
        raise MtranError(f"distributed run: {e}") from None
    host, _, port = (coordinator or "").rpartition(":")
    if coordinator is not None and not (host and port.isdigit() and 0 < int(port) < 65536):
        raise MtranError(f"distributed run: coordinator {coordinator!r}: expected HOST:PORT (a port 1 to 65535)")
    if num_processes is not None and process_id is not None and not 0 <= process_id < num_processes:
        raise MtranError(f"distributed run: process id {process_id} is not in 0..{num_processes - 1}")
    try:
        jax.distributed.initialize(coordinator, num_processes, process_id)
    except Exception as e:  # unreachable coordinator, missing values: one line, no traceback
        raise MtranError(f"distributed run: jax.distributed.initialize failed: {str(e).splitlines()[0]}") from None


def _int(text: str | None) -> int | None:
    if text is None:
        return None
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"expected an integer, got {text!r}") from None


def is_primary() -> bool:
    return jax.process_index() == 0


def replicated() -> NamedSharding:
    """Every device of every process holds the whole value."""
    return NamedSharding(Mesh(np.array(jax.devices()), ("pop",)), P())


def state_sharding(mesh: Mesh | None) -> NamedSharding | None:
    """Where a run's state lives between generations: whole on every device of every process, or of
    the backend's mesh in one process (None: one device)."""
    if jax.process_count() > 1:
        return replicated()
    return None if mesh is None else NamedSharding(mesh, P())


def replicate(tree):
    """Host values that are the same on every process, as global fully replicated arrays."""
    if jax.process_count() == 1:
        return jax.tree.map(jax.numpy.asarray, tree)
    sh = replicated()

    def put(x):
        x = np.asarray(x)
        return jax.make_array_from_callback(x.shape, sh, lambda index: x[index])

    return jax.tree.map(put, tree)


def agreed_signal(got: int | None, generation: int) -> int | None:
    """The signal any process received, the same on every process at generation boundary
    ``generation``: each stops at the same boundary, so no process waits in a collective that the
    others left. SIGINT (and SIGTERM where our handler holds it) through one all-gather of the flags;
    SIGTERM in a multi-process run is first caught by JAX's preemption service, whose sync point
    (``reached_preemption_sync_point``, called every generation) says when all processes reached it."""
    if jax.process_count() == 1:
        return got
    import signal

    from jax.experimental import multihost_utils

    top = int(np.max(multihost_utils.process_allgather(np.int32(got or 0))))
    if top:
        return top
    try:
        preempted = multihost_utils.reached_preemption_sync_point(generation)
    except RuntimeError:  # the preemption service is off (jax_enable_preemption_service)
        preempted = False
    return int(signal.SIGTERM) if preempted else None
