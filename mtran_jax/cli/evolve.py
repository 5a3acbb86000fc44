"""``mtran evolve``: a new or resumed run from the command line, the process set up before JAX starts (the
backend, XLA's determinism, the compilation cache, several processes)."""

from __future__ import annotations

import json
import shlex  # here, not in _go_on: the signal watcher thread calls it
import sys
from pathlib import Path

from .. import _env, backends
from ..errors import MtranError
from ..jsonfile import read_json
from ..settings import CHOICES
from .options import DEFAULT_JOB, _set_keys, common, settings_from
from .parser import at_least, optimizer_name, parse_seeds, seed


def _intended_backend(args) -> str:
    """The backend a run will use, known before JAX starts: --backend, else the resumed run's own,
    else the settings' run.backend ("auto" where it cannot tell)."""
    if args.backend:
        return args.backend
    if args.resume:
        try:
            return read_json(Path(args.resume) / "config.json")["backend"]
        except (MtranError, KeyError, TypeError):
            return "auto"  # evolve reports the bad folder
    return settings_from(args).run.backend


SETTING_OPTIONS = ("set", "settings", "population", "seed", "paper", "seconds", "terrain")  # on resume: checked


def _resume(args, log):
    from ..run import folder as runfolder
    from ..run import runner

    if args.force or (args.out is not None and Path(args.out).resolve() != Path(args.resume).resolve()):
        raise MtranError(f"--resume {args.resume}: a resumed run stays in its folder; drop --out and --force")
    cfg = None
    if any(getattr(args, o) not in (None, False, []) for o in SETTING_OPTIONS):
        if why := runfolder.not_a_run(Path(args.resume)):
            raise MtranError(f"--resume {args.resume}: {why}")
        from .. import settings as S

        saved = read_json(Path(args.resume) / "config.json")["settings"]
        frozen = S.load(saved=saved, source=f"--resume {args.resume}: config.json")
        cfg = settings_from(args, frozen)  # the run's own settings, with what the user changed on top
    return runner.evolve(
        args.config,  # given, it must be the run's own
        resume=args.resume,
        cfg=cfg,
        seeds=parse_seeds(args.seeds) if args.seeds is not None else None,
        generations=args.generations,
        progress=not args.quiet,
        backend=args.backend,
        optimizer=args.optimizer,
        log=log,
        time_limit=args.time_limit,
        signals=args.signals,
        video=not args.no_video,
        live=(args.log,) if args.log else (),
    )


def _new_run(args, log):
    from ..robot.morphology import load
    from ..run import runner

    if args.seed is not None and args.seeds is not None:
        raise MtranError(f"give --seed or --seeds, not both (--seeds {args.seed} is one run of seed {args.seed})")
    if args.seeds is not None and "run.seed" in _set_keys(args):
        raise MtranError("give --set run.seed or --seeds, not both (--seeds gives every run its seed)")
    config = DEFAULT_JOB["config"] if args.config is None else args.config
    if args.config is None:
        if args.population is None and not args.paper:
            args.population = DEFAULT_JOB["ga.population"]
        if args.generations is None and not args.paper:
            args.generations = DEFAULT_JOB["ga.generations"]
        print(
            f"mtran evolve: the embedded default: {config}, population {args.population or 150}, "
            f"{args.generations or 150} generations of 15 s episodes (about 3 minutes on a 2-core CPU); "
            "--paper for Table I in full",
            file=sys.stderr,
        )
    cfg = settings_from(args)
    load(config)  # a bad configuration fails before anything is written
    return runner.evolve(
        config,
        args.out or f"runs/{Path(str(config)).stem}",
        cfg,
        seeds=parse_seeds(args.seeds) if args.seeds is not None else None,
        backend=backends.pick(args.backend or cfg.run.backend, args.deterministic),
        optimizer=args.optimizer,
        force=args.force,
        progress=not args.quiet,
        log=log,
        time_limit=args.time_limit,
        signals=args.signals,
        video=not args.no_video,
        live=(args.log,) if args.log else (),
    )


def _go_on(out: Path) -> str:
    """How a stopped run goes on: the resume command (shell-quoted, to paste back), or the same again."""
    if (out / "config.json").exists():
        return f"resume with mtran evolve --resume {shlex.quote(str(out))}"
    return "run the same command again"


def cmd_evolve(args) -> int:
    from ..run import distributed, runner, signals

    backend = _intended_backend(args)
    if backend == "cpu":
        runner.cpu_only()
    if not _determinism(args):  # not for warp (_env.compilation_cache)
        _env.compilation_cache()
    if not (args.distributed or args.coordinator) and (args.num_processes, args.process_id) != (None, None):
        raise MtranError("--num-processes and --process-id join a run of several processes: give --coordinator too")
    if args.distributed or distributed.requested(args.coordinator):
        distributed.initialize(args.coordinator, args.num_processes, args.process_id)
        args.quiet = args.quiet or not distributed.is_primary()
    log = (lambda s: print(s, file=sys.stderr)) if distributed.is_primary() else (lambda s: None)
    if args.time_limit is not None and not 0 < args.time_limit < float("inf"):
        raise MtranError(f"--time-limit {args.time_limit}: expected a positive number of seconds")
    out = Path(args.resume or args.out or f"runs/{Path(str(args.config or DEFAULT_JOB['config'])).stem}")
    primary = distributed.is_primary()  # the signal lines go to the descriptor: sys.stderr may be redirected
    args.signals.say = lambda s: primary and signals.stderr_line(f"mtran evolve: {s}")
    args.signals.on_abort.append(lambda: signals.stderr_line(f"mtran evolve: stopped at once: {_go_on(out)}"))
    try:
        res = _resume(args, log) if args.resume else _new_run(args, log)
    except KeyboardInterrupt:  # during start-up: the last complete checkpoint stays
        print(f"mtran evolve: interrupted: {_go_on(out)}", file=sys.stderr)
        return 130
    if res.interrupted_at is not None:
        where = f": {_go_on(res.out)}" if res.out is not None else ""
        print(f"mtran evolve: stopped by a signal at generation {res.interrupted_at}{where}", file=sys.stderr)
        return 130
    best = res.best if distributed.is_primary() else []
    for b in best:
        share = (b.get("robustness") or {}).get("share")
        robust = {} if share is None else {"robust_share": round(share, 3)}  # the median over fresh worlds / nominal
        print(json.dumps({"seed": b["seed"], "best_fitness": round(b["fitness"], 4), **robust, "out": str(res.out)}))
    from ..model.fitness import WORST

    failed = [str(b["seed"]) for b in best if b["fitness"] <= WORST]
    if failed:  # the run is kept (resumable, its report written); the exit code says it found nothing
        where = f"; the run is kept in {res.out}" if res.out is not None else ""
        print(f"mtran evolve: error: no valid gait found for seed {', '.join(failed)} (every individual failed: "
              f"non-finite physics or past the limits; see the warnings){where}", file=sys.stderr)  # fmt: skip
        return 1
    return 0


def _determinism(args) -> bool:
    """XLA's deterministic GPU ops, decided before JAX starts: on with --deterministic or for the mjx
    backend (unless MTRAN_DETERMINISTIC=0), off for warp (its kernels are not repeatable anyway).
    Returns whether the run will be on warp."""
    import os

    from ..backends import WARP_NOT_REPEATABLE, warp_available

    name = _intended_backend(args)
    if name == "warp" and args.deterministic:
        raise MtranError(WARP_NOT_REPEATABLE)
    warp = name == "warp" or (name == "auto" and not args.deterministic and warp_available() and _env.gpu_likely())
    if args.deterministic or (not warp and os.environ.get("MTRAN_DETERMINISTIC", "1") != "0"):
        _env.set_deterministic(True)
    elif warp:
        _env.set_deterministic(False)
    return warp


def evolve_parser(p) -> None:
    p.add_argument("config", nargs="?", help="preset or file (default: the embedded default job)")
    p.add_argument("--population", type=int)
    p.add_argument("--generations", type=int)
    p.add_argument("--seed", type=seed)
    p.add_argument("--seeds", metavar="0-9", help="several runs in one batch")
    p.add_argument("--seconds", type=float, help="episode length (paper: 15)")
    p.add_argument("--out", metavar="DIR")
    p.add_argument("--paper", action="store_true", help="Table I in full: 150 x 150, 15 s")
    p.add_argument("--resume", metavar="RUN_DIR")
    p.add_argument(
        "--backend",
        choices=CHOICES["run.backend"],
        help="auto: warp on a GPU with warp-lang, else mjx on a GPU, else cpu",
    )
    p.add_argument(
        "--deterministic", action="store_true", help="bitwise repeatable: auto picks mjx (XLA deterministic ops) or cpu"
    )
    p.add_argument("--optimizer", type=optimizer_name, help="ga, es or evosax:NAME (any evosax strategy: evosax extra)")
    p.add_argument("--force", action="store_true", help="replace a run already in --out")
    p.add_argument(
        "--time-limit", type=float, metavar="SECONDS", help="stop, checkpointed, before passing this wall time"
    )
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--no-video", action="store_true", help="the report without the best gait's video")
    p.add_argument("--log", choices=("tensorboard",), help="live curves beside metrics.jsonl (tensorboard extra)")
    g = p.add_argument_group("several processes / hosts (jax.distributed; or JAX_COORDINATOR_ADDRESS etc.)")
    g.add_argument("--distributed", action="store_true", help="join with JAX's cluster detection (Slurm, Open MPI)")
    g.add_argument("--coordinator", metavar="HOST:PORT", help="address of process 0")
    g.add_argument("--num-processes", type=at_least(1), metavar="N")
    g.add_argument("--process-id", type=at_least(0), metavar="I")
    common(p)
    p.set_defaults(func=cmd_evolve)
