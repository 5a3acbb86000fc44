"""A run: automatic locomotion design for one configuration, as the paper's ALPG.

``evolve`` decides what the run is (a new one, checked before its folder exists, or a resumed one,
checked against its config.json and checkpoints), builds the model, the backend and the optimizer,
and hands the generation step to the loop (``loop.train``) with the run folder as callbacks
(``callbacks.py``). Several runs (seeds) share one batch along a leading axis; each draws the random
stream it would draw alone.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import functools
import json
import time
from pathlib import Path

import jax
import numpy as np

from .. import settings as S
from ..errors import MtranError, WriteError
from ..model import episode
from ..optim import es, optimizers
from ..robot import mjcf, morphology, tree
from ..sim import backend, memory, worlds
from . import callbacks, checkpoint, distributed
from . import folder as runfolder
from . import live as live_curves
from .loop import Loop, init_state, make_step, train
from .setup import RunSpec, Setup, _frozen, _new_setup, _resume_setup, _source, given_settings, identity


@dataclasses.dataclass
class Result:
    out: Path | None
    history: list[list[dict]]  # per run, per generation
    best: list[dict]  # per run: genome and metrics
    stopped: list[str]
    warnings: list[str] = dataclasses.field(default_factory=list)  # e.g. warp overflows, one line each
    interrupted_at: int | None = None  # the generation a signal stopped the run at (checkpointed there)


def finished(r: Result) -> Result:
    """``r``; for a run a signal stopped (checkpointed, its ``best`` empty) a KeyboardInterrupt saying
    where it stands, so that a script built on ``evolve`` stops there rather than reading a partial run."""
    if r.interrupted_at is not None:
        where = f", checkpointed in {r.out}: the same command goes on" if r.out is not None else ""
        raise KeyboardInterrupt(f"stopped by a signal at generation {r.interrupted_at}{where}")
    return r


def pool_sizes(backend: str, mjm, cfg: S.Typed):
    """warp's contact and constraint-row sizes from the settings (0: from the structure); None else."""
    if backend != "warp":
        return None
    from ..sim.mjx import warp_sizes

    phy = cfg.physics
    return warp_sizes(mjm, phy.contacts, phy.rows)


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
        if devices:
            raise MtranError(f"setting run.devices: {devices}; a multi-process run uses every process's devices (0)")
        return backend.make(name, mjm, ep, jax.devices(), sizes)
    return backend.make(name, mjm, ep, backend.local_devices(devices) if name != "cpu" else None, sizes)


def _releasing(fn):
    """``fn(..., signals=, held=[])``: the locks it appends to ``held`` are released however it ends; a
    signal handler is installed for it unless the caller passes one (and then restored)."""

    @functools.wraps(fn)
    def run(*args, signals=None, **kwargs):
        held: list = []
        sig = signals or callbacks.Signals(kwargs.get("log"), hard=False)  # the process is the caller's

        def release():
            for lock in held:
                lock.release()

        sig.on_abort.insert(0, release)  # a second signal ends the process: the locks go first
        try:
            return fn(*args, **kwargs, signals=sig, held=held)
        finally:
            release()
            sig.on_abort.remove(release)
            if signals is None:
                sig.restore()

    return run


def _restore(setup: Setup, ckpt, run_id: str, loop: Loop, log) -> Loop:
    """The newest readable checkpoint of the run into ``loop`` (damaged ones skipped, said so)."""
    gen, restored, meta, warnings = ckpt.restore(loop.state)
    ours = {run_id, identity(setup.saved, empty=True), identity(setup.saved, legacy=True)}  # earlier versions
    if meta.get("identity", run_id) not in ours:  # runs before identities were kept have none
        raise MtranError(
            f"--resume {setup.out}: its checkpoints belong to another run, or config.json was edited since "
            "(structure, settings, seeds, backend or optimizer differ): restore config.json or start a new run"
        )
    for w in [*warnings, ckpt.set_aside()]:
        if w:
            log(f"warning: {w}")
    state = distributed.replicate(restored._replace(active=np.asarray(meta["active"], bool)))
    stopped = [
        s if not a else "generations" for s, a in zip(meta.get("stopped", loop.stopped), meta["active"], strict=True)
    ]
    log(f"resumed {setup.out} at generation {gen}")
    return Loop(state, meta["history"], stopped, warnings=list(warnings))


def _guarded(step, setup: Setup):
    """The generation step, a device out of memory turned into one line naming the setting."""

    def run(state):
        try:
            return step(state)
        except Exception as e:
            if "RESOURCE_EXHAUSTED" not in str(e) and "out of memory" not in str(e).lower():
                raise
            key, n = setup.t.population(setup.optimizer)
            raise MtranError(
                f"{setup.backend}: out of device memory with {n * len(setup.seeds):,} individuals: lower {key}"
            ) from None

    return run


def _folder_callbacks(setup: Setup, loop: Loop, resumed: bool, log) -> tuple[list, Loop]:
    """The run folder's callbacks (checkpoints opened and, on resume, restored; then config.json written:
    a refused resume changes nothing)."""
    frozen = _frozen(setup.config_data, setup.cfg, setup.seeds, setup.backend, setup.optimizer)
    run = setup.t.run
    ckpt = checkpoint.Checkpoints(setup.out / "checkpoints", run.checkpoint_every, run.keep_checkpoints)
    run_id = identity(frozen)
    try:
        if resumed and ckpt.steps():
            loop = _restore(setup, ckpt, run_id, loop, log)
        elif resumed:  # stopped before its first checkpoint: nothing to continue from
            log(f"warning: {setup.out} has no checkpoint yet; the run starts again from its first generation")
        total = setup.t.ga.generations
        if resumed and total < loop.generation:  # refused before config.json changes
            raise MtranError(f"--generations {total}: the run in {setup.out} has done {loop.generation} already")
        if distributed.is_primary():
            runfolder.write(setup.out / "config.json", json.dumps(frozen, indent=1))
    except BaseException:
        ckpt.close()
        raise
    return [
        callbacks.MetricsFile(setup.out, setup.seeds),
        callbacks.Checkpointing(ckpt, run.checkpoint_every, run_id),
    ], loop


def _best(setup: Setup, loop: Loop) -> list[dict]:
    best = []
    for r, seed in enumerate(setup.seeds):
        g = jax.tree.map(lambda x, r=r: np.asarray(x[r]), loop.state.best)
        last = loop.history[r][-1] if loop.history[r] else {}
        best.append({"seed": seed, "fitness": float(loop.state.best_fitness[r]), "genome": g, "last": last})
    return best


@_releasing
def evolve(config=None, out=None, cfg=None, *, log=None, signals=None, held=None, **options) -> Result:
    """Evolves CPG networks for a configuration (a preset name, a file, decoded JSON or a ``Morphology``)
    into ``out``; returns the histories and best genomes. ``cfg``: the settings, a whole tree, part of one
    (``{"ga": {"population": 40}}``, the rest the defaults) or a preset name or file. ``options``: the rest
    of a ``RunSpec`` (seeds, backend, optimizer, resume, generations, force, time_limit, live, progress,
    outputs, video). With ``resume`` the run in that folder continues from its last complete checkpoint
    (``generations`` may extend it); anything else that differs is refused. With ``time_limit`` (seconds
    of wall time) the run stops, checkpointed, before a generation that would end past it (the last
    generation's time is the estimate); resuming continues it. SIGINT or SIGTERM stops it at the next
    generation boundary, checkpointed (``interrupted_at``; ``finished`` turns that into a
    KeyboardInterrupt), or during start-up at the next safe point (KeyboardInterrupt); ``signals``: a
    handler the caller installed earlier (the CLI, before JAX loads); ``log``: where its lines go.
    ``held``: the decorator's lock of the run folder, always released."""
    return run(spec(config, out, cfg, **options), log or (lambda s: None), signals, held)


def spec(config=None, out=None, cfg=None, **options) -> RunSpec:
    """A ``RunSpec``; an option it does not have is one line naming the nearest it has."""
    known = [f.name for f in dataclasses.fields(RunSpec)]
    for k in options:
        if k not in known:
            close = difflib.get_close_matches(k, known, n=1)
            raise MtranError(f"evolve: no option {k!r}" + (f" (did you mean {close[0]}?)" if close else ""))
    return RunSpec(config, out, cfg, **options)


def run(spec: RunSpec, log, signals: callbacks.Signals, held: list) -> Result:
    """The run ``spec`` asks for (``evolve``): its settings checked once, then set up, built, trained and
    reported."""
    started = time.time()
    _check_options(spec.time_limit, spec.live, spec.out if spec.resume is None else spec.resume)
    given = given_settings(spec)
    setup = _resume_setup(spec, given, held) if spec.resume is not None else _new_setup(spec, given, held)
    resumed = spec.resume is not None
    morph = morphology.parse(setup.config_data, _source(setup.config_data, spec.config))
    log(f"mtran evolve: {morph.name}, backend {setup.backend} ({_where(setup.backend)}), {_optimizer_text(setup)}, "
        f"output {setup.out}")  # fmt: skip
    if setup.backend == "mjx" and (note := tree.mjx_depth_note(morph, setup.t.physics.root)):
        log(f"mtran evolve: {note}")
    signals.check()
    sim, opt, step = _build(setup, morph)
    loop = _first_loop(opt, setup.seeds, morph.num)
    cbs, trained = [], False
    try:
        if setup.out is not None:
            cbs, loop = _folder_callbacks(setup, loop, resumed, log)
        loop = _continue(setup, loop, spec.generations, resumed, log)
        cbs += _watchers(setup, sim, loop, spec.progress, (spec.time_limit, started), spec.live, log)
        signals.check()
        trained = True
        ga = setup.t.ga
        loop = train(step, loop, ga.generations, (ga.stop_tolerance, ga.stop_window), cbs + [signals])
        return _result(setup, loop, morph, spec.outputs, log, spec.video, sim)
    except WriteError as e:  # a full disk: where the run stopped, and what a resume will use
        raise WriteError(f"{e}: {_stopped_at(setup, loop)}") from None
    finally:
        sim.close()
        for cb in cbs if not trained else []:  # a start that failed: the checkpoints closed, nothing saved
            with contextlib.suppress(Exception):
                cb.stopping(loop)


def _stopped_at(setup: Setup, loop: Loop) -> str:
    """Where a run that could not write stopped, and the checkpoint (complete on disk) a resume uses."""
    done = checkpoint.Checkpoints.committed_in(setup.out / "checkpoints") if setup.out is not None else []
    where = f"stopped at generation {loop.generation}; "
    if not done:
        return where + "no checkpoint is complete: free space, then run the same command again"
    return where + f"the last complete checkpoint is generation {done[-1]}: free space, then {_resume_line(setup.out)}"


def _resume_line(out: Path) -> str:
    import shlex

    return f"resume with mtran evolve --resume {shlex.quote(str(out))}"


def _watchers(setup: Setup, sim, loop: Loop, progress: bool, limit: tuple, live, log) -> list:
    """The callbacks that watch a run: warp's overflow, generations with none valid, the progress bar,
    the time limit (``limit``: seconds and the run's start), live curves."""
    cbs = [callbacks.Overflow(getattr(sim, "sizes", None), log), callbacks.NoneValid(setup.seeds, log)]
    cbs += [callbacks.Progress(setup.t.ga.generations)] if progress else []
    cbs += [callbacks.TimeLimit(limit[0], limit[1], loop.generation)] if limit[0] is not None else []
    return cbs + ([live_curves.TensorBoard(setup.out, setup.seeds, loop.generation)] if live else [])


def _first_loop(opt, seeds: list[int], num: int) -> Loop:
    """The loop before its first generation: every run from its seed, no history yet."""
    return Loop(distributed.replicate(init_state(opt, seeds, num)), [[] for _ in seeds], ["generations"] * len(seeds))


def _check_options(time_limit, live, out) -> None:
    """A time limit that is a positive number of seconds; live loggers known, installed and given a run
    folder: before anything starts."""
    callbacks.TimeLimit.check(time_limit)
    for name in live:
        if name not in live_curves.LOGGERS:
            raise MtranError(f"--log {name}: not one of {', '.join(live_curves.LOGGERS)}")
        if out is None:
            raise MtranError(f"--log {name}: writes beside metrics.jsonl: give the run a folder (out)")
        live_curves.writer_class()


def _result(setup: Setup, loop: Loop, morph, outputs: bool, log, video: bool, sim) -> Result:
    """The run's result; a finished (or time-limited) run's report written into its folder, each best
    gait judged for robustness on the run's backend first (``sim``)."""
    if loop.reason is not None and loop.reason.startswith("signal"):
        gen, n = loop.generation, len(setup.seeds)
        return Result(setup.out, loop.history, [], [f"{loop.reason} at generation {gen}"] * n, loop.warnings, gen)
    if loop.reason == "time limit":
        log(f"time limit: stopped at generation {loop.generation} (resume to continue)")
    for seed, why in zip(setup.seeds, loop.stopped, strict=True):
        if why.startswith("mean fitness constant"):  # §III-D's rule ended it before ga.generations
            log(f"seed {seed}: {why}, the stop rule (ga.stop_tolerance=0 turns it off)")
    result = Result(setup.out, loop.history, _best(setup, loop), loop.stopped, loop.warnings)
    if setup.t.robustness.select > 0:
        _select(sim, setup, loop, result, log)
    if setup.out is not None and outputs:
        _judge(sim, setup, result, log)
    if setup.out is not None and outputs and distributed.is_primary():
        from ..analysis import report

        report.write_run(setup.out, morph, setup.config_data, setup.t, result, log, video)
    return result


def _select(sim, setup: Setup, loop: Loop, result: Result, log) -> None:
    """Each seed's best gait chosen on validation worlds (``select.choose``); the checkpointed state
    keeps the best so far, so a resumed run chooses again from the same state."""
    from ..analysis import select

    if jax.process_count() > 1:  # the batch would have to be one global array over the processes
        log("selection: not made in a run of several processes (the best so far is reported)")
        return
    population = getattr(loop.state.opt, "population", None)
    result.best = select.choose(sim, result.best, population, setup.seeds, setup.t, sim.mjm, sim.ep)
    for b in result.best:
        log(f"seed {b['seed']}: selection: {select.line(b['selection'])}")


def _judge(sim, setup: Setup, result: Result, log) -> None:
    """Each seed's best gait judged in fresh worlds and by the chaos probe (``robustness.judge``), one
    batch on the run's own backend; the record goes into its best entry and into the log."""
    from ..analysis import robustness

    if jax.process_count() > 1:  # the batch would have to be one global array over the processes
        log("robustness: not judged in a run of several processes (mtran simulate judges its best.json)")
        return
    genomes = jax.tree.map(lambda *x: np.stack(x), *[b["genome"] for b in result.best])
    records = robustness.judge(sim, genomes, setup.seeds, setup.t, sim.mjm, sim.ep)
    for b, rec in zip(result.best, records or [], strict=False):
        b["robustness"] = rec
        log(f"seed {b['seed']}: robustness: {robustness.line(rec)}")


def _build(setup: Setup, morph) -> tuple:
    """(the backend object, the optimizer, the generation step) of a run."""
    t = setup.t
    mjm = mjcf.build_model(morph, t, connection_sensors=False)
    opt = optimizers.make(setup.optimizer, t, morph)
    island = (t.island.interval, t.island.migrants) if len(setup.seeds) > 1 else (0, 0)
    if island[0] > 0 and opt.migrate is None:
        raise MtranError(f"setting island.interval: the {setup.optimizer} optimizer has no population to migrate")
    if setup.backend != "cpu":
        memory.check_device(mjm, t, len(setup.seeds), setup.optimizer, setup.backend)
    sizes = pool_sizes(setup.backend, mjm, t)
    ep = episode.make_episode(mjm, morph, t)
    sim = make_backend(setup.backend, mjm, ep, t.run.devices, sizes)
    return sim, opt, _guarded(make_step(opt, sim, island, worlds.replicas(t, mjm, ep)), setup)


def _optimizer_text(setup: Setup) -> str:
    """The optimizer's name; for the ES, what an even es.population evaluates (the mean and pairs: 1 + 2k)."""
    n = setup.t.es.population
    m = es.evaluated(n)
    if setup.optimizer != "es" or m == n:
        return setup.optimizer
    k = (m - 1) // 2
    return f"es (es.population {n} evaluates {m}: its mean and {k} antithetic pair{'s' * (k != 1)})"


def _where(backend: str) -> str:
    where = {"mjx": "MJX (jax impl)", "warp": "MJX (warp impl)"}.get(backend, "MuJoCo C on all CPU cores")
    return where + (f" on {jax.default_backend().upper()}" if backend != "cpu" else "")


def _continue(setup: Setup, loop: Loop, generations: int | None, resumed: bool, log) -> Loop:
    """A resumed run's generations checked; a run that stopped on its rule and is given more restarts;
    a finished one is said so (its report is written again)."""
    total, done = setup.t.ga.generations, loop.generation
    if resumed and generations is not None and not bool(np.any(loop.active)) and done < total:
        loop.state = loop.state._replace(active=distributed.replicate(np.ones(len(setup.seeds), bool)))
        loop.stopped = ["generations"] * len(setup.seeds)
    elif resumed and (done >= total or not bool(np.any(loop.active))):
        why = f"all {total} generations" if done >= total else f"stopped by its rule at generation {done}"
        log(f"{setup.out} is finished ({why}); its report is written again; --generations N goes on")
    return loop
