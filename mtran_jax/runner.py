"""The run loop: automatic locomotion design for one configuration, as the paper's ALPG.

``generation_step(state) -> (state, metrics)`` is one jitted program on the ``mjx``
backend (evaluation and reproduction); on the ``cpu`` backend evaluation runs on MuJoCo C
between two jitted halves. The Python loop around it only does I/O: an orbax checkpoint
every generation, ``metrics.jsonl``, the progress line. Several runs (seeds) share one
batch along a leading axis; each draws the random stream it would draw alone.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import sys
import time
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from . import _env, backends, checkpoint, distributed, episode, fitness, memory, mjcf, morphology, optimizers, runfolder
from . import settings as S
from .errors import MtranError
from .genome import Genome

RESUMABLE = {"ga.generations", "run.devices"}  # settings a resumed run may change


class RunState(NamedTuple):
    opt: Any  # optimizer state, leading axis = runs
    generation: jax.Array  # int32, generations done
    best: Genome  # best genome so far, per run
    best_fitness: jax.Array  # (runs,)
    active: jax.Array  # (runs,) bool: False once a run met its stop criterion


@dataclasses.dataclass
class Result:
    out: Path | None
    history: list[list[dict]]  # per run, per generation
    best: list[dict]  # per run: genome and metrics
    stopped: list[str]
    warnings: list[str] = dataclasses.field(default_factory=list)  # e.g. warp overflows, one line each
    interrupted_at: int | None = None  # the generation a signal stopped the run at (checkpointed there)


def _sizes(backend: str, mjm, phy):
    """warp's contact and constraint-row sizes from the settings (0: from the structure)."""
    if backend != "warp":
        return None
    from .rollout import warp_sizes

    return warp_sizes(mjm, phy["contacts"], phy["rows"])


def _overflow_line(n: int, gen: int, sizes) -> str:
    return (
        f"generation {gen}: warp dropped contacts or constraint rows in {n} individuals (their physics is wrong): "
        f"raise physics.contacts (now {sizes.contacts} per world) or physics.rows (now {sizes.rows} per world)"
    )


def versions() -> dict:
    import optax
    import orbax.checkpoint as ocp

    from . import __version__

    return {
        "mtran_jax": __version__,
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "optax": optax.__version__,
        "orbax": getattr(ocp, "__version__", "?"),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),  # --xla_gpu_deterministic_ops: a repeatable GPU run
    }


def pick_backend(name: str, deterministic: bool = False) -> str:
    """``auto``: warp on a GPU where warp-lang imports, else mjx on a GPU, else cpu (``backends.pick``)."""
    return backends.pick(name, deterministic)


def cpu_only() -> None:
    """Keep this process's JAX on the CPU (call before JAX's first use). A cpu-backend run on a GPU
    host would otherwise start JAX's GPU client, which takes 75% of the card's memory at start-up:
    a GPU run beside it then fails to allocate."""
    jax.config.update("jax_platforms", "cpu")


def make_backend(name: str, mjm, ep, devices: int = 0, sizes=None):
    """The backend object (``backends.make``); ``devices``: how many local devices the mjx and warp
    backends shard the population over (0: all; every process's, in a multi-process run)."""
    if jax.process_count() > 1:
        if name != "mjx":
            raise MtranError(
                f"a multi-process run needs --backend mjx (the {name} backend runs on one device of one host)"
            )
        return backends.make(name, mjm, ep, jax.devices(), sizes)
    local = jax.local_devices()
    return backends.make(name, mjm, ep, local[: devices or len(local)], sizes)


def _generation_metrics(m: fitness.Metrics) -> dict:
    """Per-run summary of one generation (arrays of shape (runs,))."""
    f = m.fitness
    valid = m.valid
    nvalid = jnp.sum(valid, axis=1)
    fv = jnp.where(valid, f, 0.0)
    mean = jnp.sum(fv, axis=1) / jnp.maximum(nvalid, 1)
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


def migrate(opt_state, generation, interval: int, migrants: int):
    """Island model: every ``interval`` generations each run (island) replaces its last
    ``migrants`` individuals by the best ``migrants`` of the previous island (a ring)."""
    pop = opt_state.population  # GA: survivors first, best first
    best = jax.tree.map(lambda x: jnp.roll(x[:, :migrants], 1, axis=0), pop)
    moved = jax.tree.map(lambda x, b: x.at[:, -migrants:].set(b), pop, best)
    now = (generation % interval) == 0
    return opt_state._replace(population=jax.tree.map(lambda a, b: jnp.where(now, a, b), moved, pop))


def make_step(opt: optimizers.Optimizer, backend, island: tuple[int, int] = (0, 0)):
    """generation_step(state) -> (state, metrics): evaluate, reproduce, keep the best. The metrics'
    ``overflow``: individuals whose simulation dropped contacts or constraint rows (warp)."""
    ask = jax.vmap(opt.ask)
    tell = jax.vmap(opt.tell)

    def after(state: RunState, pop: Genome, m: fitness.Metrics):
        new_opt = tell(state.opt, pop, m.fitness)
        if island[0] > 0 and island[1] > 0 and opt.name == "ga":
            new_opt = migrate(new_opt, state.generation + 1, *island)
        gm = _generation_metrics(m)
        champ = jax.tree.map(
            lambda x: jnp.take_along_axis(x, gm["index"].reshape((-1, 1) + (1,) * (x.ndim - 2)), 1)[:, 0], pop
        )
        better = gm["best"] > state.best_fitness
        keep = lambda new, old, c: jnp.where(c.reshape((-1,) + (1,) * (new.ndim - 1)), new, old)  # noqa: E731
        best = jax.tree.map(lambda n, o: keep(n, o, better & state.active), champ, state.best)
        best_f = jnp.where(better & state.active, gm["best"], state.best_fitness)
        new_opt = jax.tree.map(lambda n, o: keep(n, o, state.active), new_opt, state.opt)
        gen = state.generation + 1
        return RunState(new_opt, gen, best, best_f, state.active), gm

    if backend.traced:

        def step(state):
            pop = ask(state.opt)
            m, overflow = backend.evaluate_with_overflow(pop)
            state, gm = after(state, pop, m)
            return state, gm | {"overflow": overflow}

        # several processes: the bookkeeping comes back whole on every one (XLA gathers it)
        return jax.jit(step, out_shardings=distributed.replicated()) if jax.process_count() > 1 else jax.jit(step)
    ask_j, after_j = jax.jit(ask), jax.jit(after)

    def step(state):
        pop = ask_j(state.opt)
        m = jax.tree.map(jnp.asarray, backend.evaluate(pop))
        state, gm = after_j(state, pop, m)
        return state, gm | {"overflow": 0}

    return step


def init_state(opt: optimizers.Optimizer, seeds: list[int], num: int) -> RunState:
    keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
    ostate = jax.vmap(opt.init)(keys)
    r = len(seeds)
    best = Genome(jnp.zeros((r, num, num), jnp.int8), jnp.zeros((r, num, 4), jnp.float32))
    return RunState(ostate, jnp.int32(0), best, jnp.full((r,), fitness.WORST - 1.0, jnp.float32), jnp.ones((r,), bool))


def _stopped(history: list[dict], cfg) -> bool:
    """The mean fitness has been constant: relative spread over the window under tolerance."""
    tol, w = cfg["ga"]["stop_tolerance"], cfg["ga"]["stop_window"]
    if tol <= 0 or len(history) < w:
        return False
    means = np.array([h["mean"] for h in history[-w:]])
    return float(np.ptp(means)) <= tol * max(abs(float(means.mean())), 1e-9)


def _frozen(config_data: dict, cfg, seeds, backend, optimizer) -> dict:
    return {
        "configuration": config_data,
        "settings": cfg,
        "seeds": list(seeds),
        "backend": backend,
        "optimizer": optimizer,
        "deterministic": _env.deterministic(),  # XLA's deterministic GPU ops in force
        "versions": versions(),
    }


def identity(frozen: dict) -> str:
    """A run's identity: a hash of what it was made with (structure, settings but those a resume may
    change, seeds, backend, optimizer); its checkpoints carry it and no other run adopts them."""
    import hashlib

    settings = {
        ns: {k: v for k, v in d.items() if f"{ns}.{k}" not in RESUMABLE} for ns, d in frozen["settings"].items()
    }
    doc = {k: frozen.get(k) for k in ("configuration", "seeds", "backend", "optimizer")} | {"settings": settings}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def _differences(old: dict, new: dict) -> list[str]:
    diffs = []
    base = S.defaults()  # a key the old run lacks (older version) had its default value
    for ns in new["settings"]:
        for k, v in new["settings"][ns].items():
            key = f"{ns}.{k}"
            if key not in RESUMABLE and old["settings"].get(ns, {}).get(k, base.get(ns, {}).get(k)) != v:
                diffs.append(key)
    for key in ("configuration", "seeds", "backend", "optimizer"):
        if old.get(key) != new.get(key):
            diffs.append(key)
    return diffs


class _Signals:
    """SIGINT and SIGTERM during the loop: the first asks the run to stop at the next generation
    boundary (checkpointed); a second SIGINT stops at once (the last complete checkpoint stays)."""

    def __enter__(self):
        import signal
        import threading

        self.got, self.old = None, {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, sig, frame):
        if self.got is not None and sig == 2:
            raise KeyboardInterrupt
        self.got = sig

    def __exit__(self, *exc):
        import signal

        for sig, h in self.old.items():
            signal.signal(sig, h)


class _Progress:
    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled, self.t0, self.done0 = total, enabled, time.time(), None

    def update(self, gen: int, best: float, mean: float):
        if not self.enabled:
            return
        if self.done0 is None:
            self.done0, self.t0 = gen - 1, time.time()
        rate = (time.time() - self.t0) / max(gen - self.done0, 1)
        eta = rate * (self.total - gen)
        bar = "#" * int(20 * gen / self.total)
        sys.stderr.write(f"\r[{bar:<20}] gen {gen}/{self.total}  best {best:9.2f}  mean {mean:9.2f}  ETA {eta:5.0f}s ")
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")


def _releasing(fn):
    """``fn(..., held=[])``: the locks it appends to ``held`` are released however it ends."""

    @functools.wraps(fn)
    def run(*args, **kwargs):
        held: list = []
        try:
            return fn(*args, **kwargs, held=held)
        finally:
            for lock in held:
                lock.release()

    return run


@_releasing
def evolve(
    config: str | Path | None = None,
    out: str | Path | None = None,
    cfg: S.Settings | None = None,
    seeds: list[int] | None = None,
    backend: str | None = None,
    optimizer: str | None = None,
    resume: str | Path | None = None,
    generations: int | None = None,
    force: bool = False,
    progress: bool = False,
    outputs: bool = True,
    log=None,
    time_limit: float | None = None,
    held: list | None = None,
) -> Result:
    """Evolves CPG networks for a configuration; returns the histories and best genomes.

    With ``resume`` the run in that folder continues from its last complete checkpoint
    (``generations`` may extend it); anything else that differs is refused. With
    ``time_limit`` (seconds of wall time) the run stops, checkpointed, before a generation
    that would end past it (the last generation's time is the estimate); resuming continues it.
    SIGINT or SIGTERM stops it at the next generation boundary, checkpointed (``interrupted_at``).
    ``held`` is the decorator's: the run folder's lock, released however the run ends.
    """
    started = time.time()
    log = log or (lambda s: None)
    if resume is not None:
        out = Path(resume)
        try:
            frozen = json.loads((out / "config.json").read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise MtranError(f"--resume {out}: not a run folder ({type(e).__name__})") from None
        if distributed.is_primary():
            held.append(runfolder.Lock(out))
        base = frozen["settings"]
        cfg_new = S.override(base, {}) if cfg is None else cfg
        if generations is not None:
            cfg_new = S.override(cfg_new, {"ga.generations": generations})
        new = _frozen(
            frozen["configuration"],
            cfg_new,
            seeds or frozen["seeds"],
            backend or frozen["backend"],
            optimizer or frozen["optimizer"],
        )
        diffs = _differences(frozen, new)
        if diffs:
            raise MtranError(f"--resume {out}: the run was made with other values of {', '.join(diffs)}")
        cfg, seeds, backend, optimizer = cfg_new, frozen["seeds"], frozen["backend"], frozen["optimizer"]
        config_data = frozen["configuration"]
    else:
        cfg = cfg or S.defaults()
        if generations is not None:
            cfg = S.override(cfg, {"ga.generations": generations})
        config_data = morphology.read(config if config is not None else "four_legged")
        seeds = list(seeds if seeds is not None else [cfg["run"]["seed"]])
        backend = pick_backend(backend or cfg["run"]["backend"])
        optimizer = optimizer or cfg["run"]["optimizer"]
        memory.check(morphology.parse(config_data, str(config_data.get("name", config))).num, cfg, len(seeds))
        if out is not None:
            out = Path(out)
            if distributed.is_primary():
                held.append(runfolder.claim(out))
                runfolder.prepare(out, force)
    morph = morphology.parse(config_data, str(config_data.get("name", config)))
    where = {"mjx": "MJX (jax impl)", "warp": "MJX (warp impl)"}.get(backend, "MuJoCo C on all CPU cores")
    where += f" on {jax.default_backend().upper()}" if backend != "cpu" else ""
    log(f"mtran evolve: {morph.name}, backend {backend} ({where}), {optimizer}, output {out}")
    mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
    ep = episode.make_episode(mjm, morph, cfg)
    opt = optimizers.make(optimizer, cfg, morph)
    phy = cfg["physics"]
    sim = make_backend(backend, mjm, ep, cfg["run"]["devices"], _sizes(backend, mjm, phy))
    island = (cfg["island"]["interval"], cfg["island"]["migrants"]) if len(seeds) > 1 else (0, 0)
    step = make_step(opt, sim, island)
    state = distributed.replicate(init_state(opt, seeds, morph.num))
    history: list[list[dict]] = [[] for _ in seeds]
    warnings: list[str] = []
    stopped = ["generations" for _ in seeds]  # why each seed's run ended (stored in the checkpoints)
    ckpt = None
    if out is not None:
        frozen = _frozen(config_data, cfg, seeds, backend, optimizer)
        if distributed.is_primary():
            (out / "config.json").write_text(json.dumps(frozen, indent=1))
        ckpt = checkpoint.Checkpoints(
            out / "checkpoints", cfg["run"]["checkpoint_every"], cfg["run"]["keep_checkpoints"]
        )
        run_id = identity(frozen)
        if resume is not None and ckpt.steps():
            gen, restored, meta, warnings = ckpt.restore(state)
            if meta.get("identity", run_id) != run_id:  # runs before identities were kept have none
                raise MtranError(
                    f"--resume {out}: its checkpoints belong to another run, or config.json was edited since "
                    "(structure, settings, seeds, backend or optimizer differ): restore config.json or start a new run"
                )
            for w in warnings:
                log(f"warning: {w}")
            state = distributed.replicate(restored._replace(active=np.asarray(meta["active"], bool)))
            history = meta["history"]
            stopped = [
                s if not a else "generations" for s, a in zip(meta.get("stopped", stopped), meta["active"], strict=True)
            ]
            log(f"resumed {out} at generation {gen}")
    total = cfg["ga"]["generations"]
    start_gen = int(state.generation)
    if resume is not None and total < start_gen:
        raise MtranError(f"--generations {total}: the run in {out} has done {start_gen} already")
    extending = resume is not None and generations is not None and not bool(np.any(np.asarray(state.active)))
    if extending and int(state.generation) < total:  # more generations asked of a run that stopped
        state = state._replace(active=distributed.replicate(np.ones(len(seeds), bool)))
        stopped = ["generations" for _ in seeds]
    bar = _Progress(total, progress)
    last = 0.0
    interrupted = None
    try:
        signals = _Signals().__enter__()
        while int(state.generation) < total and bool(np.any(np.asarray(state.active))):
            t0 = time.time()
            if signals.got is not None:
                interrupted = signals.got
                gen, active = int(state.generation), np.asarray(state.active)
                if ckpt is not None and gen and gen % cfg["run"]["checkpoint_every"]:
                    meta = {"generation": gen, "history": history, "active": active.tolist(), "stopped": stopped}
                    ckpt.save(gen, state, meta | {"identity": run_id}, force=True)
                break
            if time_limit is not None and t0 - started + last > time_limit:
                gen, active = int(state.generation), np.asarray(state.active)
                stopped = [f"time limit at generation {gen}" if a else s for s, a in zip(stopped, active, strict=True)]
                if ckpt is not None and gen % cfg["run"]["checkpoint_every"]:  # resume where it stopped
                    meta = {"generation": gen, "history": history, "active": active.tolist(), "stopped": stopped}
                    ckpt.save(gen, state, meta | {"identity": run_id}, force=True)
                if gen == start_gen:  # nothing done: resuming again would not get further
                    raise MtranError(
                        f"--time-limit {time_limit:g} s: reached before the first generation of this run "
                        f"(start-up took {t0 - started:.0f} s): give it more time"
                    )
                log(f"time limit: stopped at generation {gen} (resume to continue)")
                break
            try:
                state, gm = step(state)
            except Exception as e:  # the device's memory: one line naming the setting, not XLA's report
                if "RESOURCE_EXHAUSTED" not in str(e) and "out of memory" not in str(e).lower():
                    raise
                n = cfg["ga"]["population"] * len(seeds)
                raise MtranError(
                    f"{backend}: out of device memory with {n:,} individuals: lower ga.population"
                ) from None
            gm = jax.tree.map(np.asarray, gm)
            secs = last = time.time() - t0
            if int(gm["overflow"]) > 0:
                warnings.append(_overflow_line(int(gm["overflow"]), int(state.generation), sim.sizes))
                log(f"warning: {warnings[-1]}")
            active = np.asarray(state.active).copy()
            gen = int(state.generation)
            for r in range(len(seeds)):
                if not active[r]:
                    continue
                row = {"generation": gen} | {k: float(gm[k][r]) for k in gm if k not in ("index", "valid", "overflow")}
                row["valid"] = int(gm["valid"][r])
                row["seconds"] = secs
                if int(gm["overflow"]):
                    row["overflow"] = int(gm["overflow"])  # of the whole batch
                history[r].append(row)
                if _stopped(history[r], cfg):
                    active[r] = False
                    stopped[r] = f"mean fitness constant at generation {gen}"
            state = state._replace(active=distributed.replicate(active))
            if out is not None:
                if distributed.is_primary():
                    _write_metrics(out, seeds, history)
                meta = {"generation": gen, "history": history, "active": active.tolist(), "stopped": stopped}
                ckpt.save(gen, state, meta | {"identity": run_id})
            bar.update(
                gen, max(h[-1]["best"] for h in history if h), float(np.mean([h[-1]["mean"] for h in history if h]))
            )
    finally:
        signals.__exit__()
        bar.close()
        if ckpt is not None:
            ckpt.close()
        sim.close()
    if interrupted is not None:
        gen = int(state.generation)
        return Result(out, history, [], [f"signal {interrupted} at generation {gen}"] * len(seeds), warnings, gen)
    best = []
    for r in range(len(seeds)):
        g = jax.tree.map(lambda x, r=r: np.asarray(x[r]), state.best)
        h = history[r][-1] if history[r] else {}
        best.append({"seed": seeds[r], "fitness": float(state.best_fitness[r]), "genome": g, "last": h})
    result = Result(out, history, best, stopped, warnings)
    if out is not None and outputs and distributed.is_primary():
        from . import report

        report.write_run(out, morph, cfg, result, log)
    return result


def _write_metrics(out: Path, seeds, history) -> None:
    for r, s in enumerate(seeds):
        folder = out if len(seeds) == 1 else out / f"seed_{s}"
        folder.mkdir(exist_ok=True)
        text = "".join(json.dumps(h) + "\n" for h in history[r])
        (folder / "metrics.jsonl").write_text(text)
