"""The generation loop, free of I/O: ``train(step, loop, total, stop, callbacks) -> loop``.

``make_step(opt, backend)`` is one generation (ask, evaluate, tell, keep the best so far) for every
run of the batch at once; ``train`` repeats it, applies the paper's stop rule per run, and lets
callbacks see each generation and ask the loop to stop (in the manner of brax's ``progress_fn``).
The run folder (checkpoints, metrics.jsonl, progress, time limit, signals) is a set of callbacks
(``callbacks.py``), so the loop itself is the same with or without one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from ..model import fitness
from ..model.genome import Genome
from ..optim import optimizers
from ..sim import worlds
from . import distributed


class RunState(NamedTuple):
    opt: Any  # optimizer state, leading axis = runs
    generation: jax.Array  # int32, generations done
    best: Genome  # best genome so far, per run
    best_fitness: jax.Array  # (runs,)
    active: jax.Array  # (runs,) bool: False once a run met its stop criterion


@dataclasses.dataclass
class Loop:
    """What the loop carries between generations, and what callbacks read."""

    state: RunState
    history: list[list[dict]]  # per run, per generation: the metrics rows
    stopped: list[str]  # per run: why it ended (or will: "generations")
    last_seconds: float = 0.0  # the last generation's wall time
    reason: str | None = None  # why the loop stopped early (a callback's), None if it ran out
    warnings: list[str] = dataclasses.field(default_factory=list)

    @property
    def generation(self) -> int:
        return int(self.state.generation)

    @property
    def active(self) -> np.ndarray:
        return np.asarray(self.state.active)


class Callback(Protocol):
    def before(self, loop: Loop) -> str | None:
        """Before a generation: a reason to stop here, or None."""

    def after(self, loop: Loop, metrics: dict) -> None:
        """After a generation (its rows are in ``loop.history``)."""

    def stopping(self, loop: Loop) -> None:
        """The loop stops early (``loop.reason`` says why) or ends."""


def generation_metrics(m: fitness.Metrics) -> dict:
    """Per-run summary of one generation (arrays of shape (runs,))."""
    f, valid = m.fitness, m.valid
    nvalid = jnp.sum(valid, axis=1)
    mean = jnp.sum(jnp.where(valid, f, 0.0), axis=1) / jnp.maximum(nvalid, 1)
    std = jnp.sqrt(jnp.sum(jnp.where(valid, (f - mean[:, None]) ** 2, 0.0), axis=1) / jnp.maximum(nvalid, 1))
    i = jnp.argmax(f, axis=1)
    pick = lambda x: jnp.take_along_axis(x, i[:, None], axis=1)[:, 0]  # noqa: E731
    return {
        "best": pick(f),
        "mean": mean,
        "std": std,
        "length": pick(m.length),
        "width": pick(m.width),
        "loss": pick(m.loss),
        "frequency": pick(m.frequency),
        "speed": pick(m.speed),
        "valid": nvalid,
        "index": i,
    }


def over_runs(fn: Callable, unbatched: bool = False) -> Callable:
    """``fn`` of one run over the leading (runs) axis: ``jax.vmap``, or, for a single run of an optimizer
    whose values do not depend on it (``Optimizer.unbatched``), the call itself: XLA compiles the
    unbatched program in about half the time."""
    batched = jax.vmap(fn)

    def run(*args):
        if not unbatched or jax.tree.leaves(args)[0].shape[0] != 1:
            return batched(*args)
        one = fn(*jax.tree.map(lambda x: x[0], args))
        return jax.tree.map(lambda x: x[None], one)

    return run


def make_step(opt: optimizers.Optimizer, backend, island: tuple[int, int] = (0, 0), replicas=None) -> Callable:
    """generation_step(state) -> (state, metrics): evaluate, reproduce, keep the best. The metrics'
    ``overflow``: individuals whose simulation dropped contacts or constraint rows (warp). With
    ``replicas`` (``worlds.Replicas``), each genome's metrics are those of its K perturbed worlds,
    drawn from each run's optimizer key and aggregated by the replica statistic."""
    ask, tell = over_runs(opt.ask, opt.unbatched), over_runs(opt.tell, opt.unbatched)

    def population(state: RunState):
        pop = ask(state.opt)
        return (pop, (pop,)) if replicas is None else (pop, worlds.replicate(replicas, pop, state.opt.key))

    def scored(m):
        return m if replicas is None else worlds.aggregate(m, replicas.stat)

    def after(state: RunState, pop: Genome, m: fitness.Metrics):
        new_opt = tell(state.opt, pop, m.fitness)
        if island[0] > 0 and island[1] > 0:
            new_opt = opt.migrate(new_opt, state.generation + 1, *island)
        gm = generation_metrics(m)
        champ = jax.tree.map(
            lambda x: jnp.take_along_axis(x, gm["index"].reshape((-1, 1) + (1,) * (x.ndim - 2)), 1)[:, 0], pop
        )
        better = gm["best"] > state.best_fitness
        keep = lambda new, old, c: jnp.where(c.reshape((-1,) + (1,) * (new.ndim - 1)), new, old)  # noqa: E731
        best = jax.tree.map(lambda n, o: keep(n, o, better & state.active), champ, state.best)
        best_f = jnp.where(better & state.active, gm["best"], state.best_fitness)
        new_opt = jax.tree.map(lambda n, o: keep(n, o, state.active), new_opt, state.opt)
        return RunState(new_opt, state.generation + 1, best, best_f, state.active), gm

    if backend.traced:

        def step(state):
            pop, batch = population(state)
            m, overflow = backend.evaluate_with_overflow(*batch)
            state, gm = after(state, pop, scored(m))
            return state, gm | {"overflow": overflow}

        # several devices or processes: the state lives whole on every device, before the first generation
        # as after each (a state on one device would compile the generation step a second time)
        where = distributed.state_sharding(getattr(backend, "mesh", None))
        if where is None:
            return jax.jit(step)
        placed = jax.jit(step, out_shardings=where)
        return lambda state: placed(jax.device_put(state, where))
    population_j, after_j = jax.jit(population), jax.jit(lambda state, pop, m: after(state, pop, scored(m)))

    def step(state):
        pop, batch = population_j(state)
        m = jax.tree.map(jnp.asarray, backend.evaluate(*batch))
        state, gm = after_j(state, pop, m)
        return state, gm | {"overflow": 0}

    return step


def init_state(opt: optimizers.Optimizer, seeds: list[int], num: int) -> RunState:
    """Every run's start: its optimizer state from ``PRNGKey(seed)``, as it would be alone."""
    keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
    ostate = over_runs(opt.init, opt.unbatched)(keys)
    r = len(seeds)
    # sensory inputs: the best has sensor weights too
    sensor = jax.eval_shape(over_runs(opt.ask, opt.unbatched), ostate).sensor
    sensor = None if sensor is None else jnp.zeros((r, num, sensor.shape[-1]), jnp.int8)
    best = Genome(jnp.zeros((r, num, num), jnp.int8), jnp.zeros((r, num, 4), jnp.float32), sensor)
    return RunState(ostate, jnp.int32(0), best, jnp.full((r,), fitness.WORST - 1.0, jnp.float32), jnp.ones((r,), bool))


def converged(history: list[dict], tolerance: float, window: int) -> bool:
    """§III-D: the mean fitness has become constant: its spread over the window under tolerance."""
    if tolerance <= 0 or len(history) < window:
        return False
    means = np.array([h["mean"] for h in history[-window:]])
    return float(np.ptp(means)) <= tolerance * max(abs(float(means.mean())), 1e-9)


def _record(loop: Loop, gm: dict, tolerance: float, window: int) -> None:
    """One generation's rows into the history; runs that met the stop rule become inactive."""
    active, gen = loop.active.copy(), loop.generation
    for r in np.flatnonzero(active):
        row = {"generation": gen} | {k: float(gm[k][r]) for k in gm if k not in ("index", "valid", "overflow")}
        row["valid"] = int(gm["valid"][r])
        row["seconds"] = loop.last_seconds
        if int(gm["overflow"]):
            row["overflow"] = int(gm["overflow"])  # of the whole batch
        loop.history[r].append(row)
        if converged(loop.history[r], tolerance, window):
            active[r] = False
            loop.stopped[r] = f"mean fitness constant at generation {gen}"
    loop.state = loop.state._replace(active=distributed.replicate(active))


def train(step: Callable, loop: Loop, total: int, stop: tuple[float, int], callbacks: Sequence[Callback] = ()) -> Loop:
    """Generations until ``total``, every run stopped (``stop``: §III-D's rule, ga.stop_tolerance and
    ga.stop_window), or a callback's reason; returns the loop."""
    tolerance, window = stop
    try:
        while loop.generation < total and bool(np.any(loop.active)):
            loop.reason = next((r for cb in callbacks if (r := cb.before(loop)) is not None), None)
            if loop.reason is not None:
                break
            t0 = time.time()
            state, gm = step(loop.state)
            loop.state, gm = state, jax.tree.map(np.asarray, gm)
            loop.last_seconds = time.time() - t0
            _record(loop, gm, tolerance, window)
            for cb in callbacks:
                cb.after(loop, gm)
    except BaseException:  # every callback stops; the first error is the one that says what happened
        for cb in callbacks:
            with contextlib.suppress(Exception):
                cb.stopping(loop)
        raise
    for cb in callbacks:
        cb.stopping(loop)
    return loop
