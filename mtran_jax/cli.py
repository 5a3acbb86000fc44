"""The ``mtran`` command: validate, show, export-mjcf, simulate, evolve, compare, info, bench.

Bad input ends with one line on stderr naming what is wrong and a non-zero exit.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import os
import re
import sys
from pathlib import Path

from . import _env
from .errors import MtranError, json_text, read_json
from .settings import CHOICES, presets

DEFAULT_JOB = {"config": "four_legged", "ga.population": 40, "ga.generations": 50}
PAPER = {"ga.population": 150, "ga.generations": 150, "episode.seconds": 15.0}


class Parser(argparse.ArgumentParser):
    """argparse whose errors are one line, with a suggestion for a misspelt option (among the options of
    the subcommand given) or the subcommand an option belongs to. No abbreviations: ``--set`` given to a
    script that has only ``--settings`` is an unknown option, not a settings file named 'KEY=VALUE'.
    A value given twice to a list option is refused, unless it was added with ``repeats=True``, and so is
    one setting given two values by ``--set``."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **{"allow_abbrev": False, **kwargs})

    def add_argument(self, *args, repeats: bool = False, **kwargs):
        if kwargs.get("type") is float:  # every number option: nan and inf are refused where they are given
            kwargs["type"] = finite
        action = super().add_argument(*args, **kwargs)
        action.repeats = repeats
        return action

    def parse_known_args(self, args=None, namespace=None):
        self.given = list(sys.argv[1:] if args is None else args)
        self._once(self.given)
        ns, extra = super().parse_known_args(args, namespace)
        for a in self._actions:  # `--configs wheel wheel` would run or tabulate the wheel twice
            v = getattr(ns, a.dest, None)
            if a.nargs in ("+", "*") and not getattr(a, "repeats", False) and isinstance(v, list):
                twice = [x for i, x in enumerate(v) if x in v[:i]]
                if twice:
                    self.error(f"argument {'/'.join(a.option_strings) or a.dest}: {twice[0]} given twice")
        for a in self._actions:  # `--out ""` would fall back to the default folder
            if a.option_strings and getattr(ns, a.dest, None) == "" and a.dest in ("out", "resume", "genome"):
                self.error(f"argument {'/'.join(a.option_strings)}: an empty name")
        pairs = {}  # `--set k=1 --set k=2`: the later would win without a word
        for p in getattr(ns, "set", None) or []:
            k, _, v = (x.strip() for x in p.partition("="))
            if pairs.setdefault(k, v) != v:
                self.error(f"argument --set: {k} given twice ({k}={pairs[k]} and {k}={v})")
        return ns, extra

    def _once(self, given: list[str]) -> None:
        """An option given twice (``--generations 3 ... --generations 1``) is refused: the later would win
        without a word. Options that collect (``--set``) may repeat; a subcommand checks its own."""
        seen: dict[str, str] = {}
        for k, word in enumerate(given):
            if word == "--":
                break
            action = self._option_string_actions.get(word.split("=", 1)[0])
            if action is None or isinstance(action, argparse._AppendAction | argparse._CountAction):
                continue
            said = word if "=" in word or action.nargs == 0 or k + 1 == len(given) else f"{word} {given[k + 1]}"
            if action.dest in seen:
                self.error(f"argument {word.split('=', 1)[0]}: given twice ({seen[action.dest]} and {said})")
            seen[action.dest] = said

    def error(self, message: str):
        hint = ""
        if "unrecognized arguments:" in message:
            bad = message.split(":", 1)[1].split()[0].split("=")[0]
            opts = [o for a in self._actions for o in a.option_strings]
            subs = {
                n: p for a in self._actions if isinstance(a, argparse._SubParsersAction) for n, p in a.choices.items()
            }
            given = next((a for a in getattr(self, "given", []) if a in subs), None)
            options = {n: [o for b in p._actions for o in b.option_strings] for n, p in subs.items()}
            owners = [n for n, o in options.items() if bad in o and n != given]
            known = opts + options.get(given, sum(options.values(), []))
            longer = sorted({o for o in known if o.startswith(bad) and len(bad) > 2})
            close = difflib.get_close_matches(bad, known, 1, 0.7)
            if given and owners and bad not in options[given]:
                hint = f" ({bad} is an option of mtran {owners[0]}, not of mtran {given})"
            elif longer:  # an abbreviation: options are given in full
                hint = f" (did you mean {' or '.join(longer)}? options are not abbreviated)"
            elif close and close[0] != bad:
                hint = f" (did you mean {close[0]}?)"
        self.exit(2, f"{self.prog}: error: {message}{hint}\n")


def finite(text: str) -> float:
    """An argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def seed(text: str) -> int:
    """An argparse type: one seed (an integer with |value| < 2^31, as ``settings.check_seeds`` asks)."""
    from .settings import check_seeds

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    try:
        return check_seeds([value], "seed")[0]
    except MtranError as e:
        raise argparse.ArgumentTypeError(str(e).removeprefix("seed: ")) from None


def optimizer_name(text: str) -> str:
    """An argparse type: ga, es or evosax:NAME (``run.optimizer``'s rule)."""
    from .settings import defaults, override

    try:
        return override(defaults(), {"run.optimizer": text})["run"]["optimizer"]
    except MtranError as e:
        raise argparse.ArgumentTypeError(str(e).removeprefix("setting run.optimizer: ")) from None


def at_least(low: int):
    """An argparse type: an integer of at least ``low`` (a bad value is the parser's one-line error)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {value}")
        return value

    return parse


def script(main) -> None:
    """Run a benchmark or experiment script's ``main()``: bad input (an MtranError) ends with one line on
    stderr naming it and exit 2, no traceback, as for ``mtran``."""
    prog = Path(sys.argv[0]).name
    try:
        if line := _env.environment_line():
            raise MtranError(line)
        main()
    except KeyboardInterrupt as e:  # Ctrl-C, or a run that a signal stopped (runner.finished says where)
        print(f"{prog}: interrupted{f': {e}' if str(e) else ''}", file=sys.stderr)
        raise SystemExit(130) from None
    except Exception as e:
        if (line := bad_input(e)) is None:
            raise
        print(f"{prog}: error: {line}", file=sys.stderr)
        raise SystemExit(2) from None


def bad_input(e: Exception) -> str | None:
    """The one line for what is the user's input or machine, not a fault of the tool: an MtranError, a
    file the user named (an OSError with its file name), a JAX backend or a MUJOCO_GL that cannot start.
    None for a fault (its traceback is kept)."""
    if isinstance(e, MtranError):
        return str(e)
    if isinstance(e, OSError):
        return None if e.filename is None else file_error(e)
    if isinstance(e, RuntimeError | AssertionError):
        return backend_failure(e)
    return None


def backend_failure(e: BaseException) -> str | None:
    """One line where ``e`` came from JAX failing to start its backends (JAX_PLATFORMS naming a device
    this machine lacks, a broken CUDA install: asked again, JAX fails again) or from MuJoCo refusing
    MUJOCO_GL. None for any other fault (its traceback is kept)."""
    if str(e).startswith(_env.BAD_RENDERER):
        return _env.renderer_line()
    if "jax" not in sys.modules:
        return None
    try:
        sys.modules["jax"].devices()
        return None
    except Exception as again:  # what JAX says, else what it raised first
        e = again if str(again).strip() else e
    plat = os.environ.get("JAX_PLATFORMS")
    why = str(e).strip().splitlines()[0] if str(e).strip() else f"no backend started ({type(e).__name__})"
    if plat:
        return f"JAX could not start JAX_PLATFORMS={plat}: {why} (unset JAX_PLATFORMS to let JAX choose)"
    return f"JAX could not start its backend: {why}"


def file_error(e: OSError) -> str:
    """A file the user named that cannot be made, read or written (an --out on a file, a missing
    folder, no permission, a full disk): one line naming it."""
    if isinstance(e, FileExistsError):  # mkdir(exist_ok=True) on a file
        return f"{str(e.filename)[:200]}: a file, not a folder"
    return f"{str(e.filename)[:200]}: {e.strerror or e}"


def output_file(path: str | Path, option: str = "--out") -> Path:
    """An output file's path, its folders made (as for every --out folder); one line where they cannot be."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise MtranError(f"{option} {file_error(e)}") from None
    return path


def _set_keys(args) -> dict[str, str]:
    """The keys the --set pairs name: key -> its pair."""
    return {p.split("=", 1)[0].strip(): p for p in getattr(args, "set", None) or []}


def _settings(args, base=None):
    from . import settings as S

    cfg = base or S.defaults()
    if getattr(args, "settings", None):
        cfg = S.from_file(args.settings, cfg)
    pairs = {}
    if getattr(args, "paper", False):
        pairs.update(PAPER)
    optimizer = getattr(args, "optimizer", None) or S.typed(cfg).run.optimizer
    for key, opt in (
        (S.population(cfg, optimizer)[0], "population"),
        ("ga.generations", "generations"),
        ("run.seed", "seed"),
        ("episode.seconds", "seconds"),
        ("physics.terrain", "terrain"),
    ):
        v = getattr(args, opt, None)
        if v is not None:
            pairs[key] = v
            if key in _set_keys(args):  # --set is applied last: it would win without a word
                raise MtranError(f"--{opt} {v} and --set {_set_keys(args)[key]} set the same setting: give one of them")
    cfg = S.override(cfg, pairs)
    return S.override(cfg, args.set or [])


def parse_seeds(text: str) -> list[int]:
    """``--seeds`` text (0-9, 1,3,5, -2--1) as a list of distinct seeds; bad text is one line."""
    from . import settings as S

    where, out = f"--seeds {text!r}", []
    for part in text.split(","):
        if m := re.fullmatch(r"\s*(-?\d+)\s*-\s*(-?\d+)\s*", part):
            a, b = int(m[1]), int(m[2])
            if b < a:
                raise MtranError(f"{where}: the range {a}-{b} is empty (write {b}-{a})")
            if b - a >= S.MAX_SEEDS:
                S.check_seeds(range(a, b + 1), where)  # names the count; the range is never listed
            out += range(a, b + 1)
            if len(out) > S.MAX_SEEDS:
                break  # check_seeds names the count
        elif re.fullmatch(r"\s*-?\d+\s*", part):
            out.append(int(part))
        else:
            raise MtranError(f"{where}: expected a list like 0-9 or 1,3,5")
    return S.check_seeds(out, where)


def cmd_validate(args) -> int:
    from . import mjcf, morphology

    morph = morphology.load(args.config)
    mjcf.build_model(morph, _settings(args))  # the settings shape the model too (physics.root, module sizes)
    n = len(morph.connections)
    m = len(morph.modules)
    print(f"{morph.name}: valid ({m} module{'s' * (m != 1)}, {morph.num} CPGs, {n} connection{'s' * (n != 1)})")
    return 0


def _summary(morph, m) -> str:
    from . import mjcf

    loops = m.neq
    conns = ", ".join(f"{morph.modules[c.active].name}.A-{morph.modules[c.passive].name}.P" for c in morph.connections)
    lines = [
        f"{morph.name}: {morph.description}",
        f"  modules {len(morph.modules)}, CPGs {morph.num}, mass {sum(m.body_mass):.2f} kg, "
        f"connections {len(morph.connections)}, closed loops {loops}",
        f"  connections: {conns or 'none'}",
        "  posture (deg): " + ", ".join(f"{mm.name} {mm.posture[0]:g}/{mm.posture[1]:g}" for mm in morph.modules),
    ]
    d = mjcf.init_data(m)
    lines.append(f"  centre of mass at rest: {d.subtree_com[1].round(3).tolist()} m")
    return "\n".join(lines)


MAX_PIXELS = 8192  # a side of a picture


def _picture_file(path: str, width: int, height: int) -> None:
    """A picture the renderer can write: a size of at least a pixel, a format known by its suffix."""
    from PIL import Image

    for name, v in (("--width", width), ("--height", height)):
        if not 1 <= v <= MAX_PIXELS:  # GL's offscreen buffers end near 16,384; 8,192 square needs 5 GB
            raise MtranError(f"{name} {v}: must be 1 to {MAX_PIXELS} pixels")
    formats = {e for e, f in Image.registered_extensions().items() if f in Image.SAVE}
    if Path(path).suffix.lower() not in formats:
        raise MtranError(f"--out {path}: name a picture file (.png, .jpg, ...), not {Path(path).suffix or 'no suffix'}")


def cmd_show(args) -> int:
    from . import mjcf, morphology

    if args.out:
        _picture_file(args.out, args.width, args.height)
    morph = morphology.load(args.config)
    m = mjcf.build_model(morph, _settings(args))
    print(_summary(morph, m))
    if args.out:
        from . import render

        try:
            render.picture(m, mjcf.init_data(m).qpos, output_file(args.out), args.width, args.height)
        except OSError as e:
            raise MtranError(f"--out {args.out}: cannot write ({e.strerror or e})") from None
        print(f"picture: {args.out}")
    return 0


def cmd_export(args) -> int:
    from . import mjcf, morphology

    morph = morphology.load(args.config)
    xml = mjcf.build_xml(morph, _settings(args))
    mjcf.check_loops(__import__("mujoco").MjModel.from_xml_string(xml), morph)
    try:
        output_file(args.out).write_text(xml)
    except OSError as e:
        raise MtranError(f"--out {args.out}: cannot write ({e.strerror or e})") from None
    print(f"MJCF: {args.out}")
    return 0


def _read_genome_file(path: str) -> dict:
    from .runfolder import best_file

    path = best_file(path, "--genome ")
    try:
        data = read_json(path)
    except MtranError as e:
        raise MtranError(f"--genome {e}") from None
    if not isinstance(data, dict):
        raise MtranError(f"--genome {path}: expected a best.json or a genome object")
    return data


def _load_genome(path: str, data: dict, num: int):
    from . import genome

    try:
        return genome.from_json(data.get("genome", data), num)
    except MtranError as e:  # name the file: "--genome F: weights must be -1, 0 or 1"
        raise MtranError(f"--genome {path}: {str(e).removeprefix('genome: ')}") from None


def _replay_structure(config, genome_file, own):
    """The structure simulate runs: ``config``, else the one a best.json was evolved on (the copy it
    keeps, or the preset it names), and a note where the gait is replayed on another layout than its own."""
    from . import morphology

    if isinstance(own, str):  # a best.json of an earlier version: the name of a preset or file
        try:
            own = morphology.read(own)
        except MtranError:
            own = None
    if config is None:
        if not isinstance(own, dict):
            raise MtranError("give a configuration (a preset or a file), or a --genome best.json (it names its own)")
        return morphology.parse(own, f"--genome {genome_file}: its configuration"), None
    morph = morphology.load(config)
    if isinstance(own, dict) and morphology.layout(own) != morphology.layout(morph):
        return morph, f"note: {genome_file} was evolved on {own.get('name', 'another structure')}; replayed on {config}"
    return morph, None


def cmd_simulate(args) -> int:
    import jax
    import numpy as np

    from . import analysis, episode, genome, mjcf, simulate
    from . import settings as S

    if args.genome and args.seed is not None:
        raise MtranError("--seed draws a random genome: give it or --genome, not both")
    data = _read_genome_file(args.genome) if args.genome else {}
    saved = data.get("settings") if not args.settings else None  # a best.json replays under its run's settings
    base = S.load(saved=saved, source=f"--genome {args.genome}: its settings") if isinstance(saved, dict) else None
    cfg = _settings(args, base)
    morph, note = _replay_structure(args.config, args.genome, data.get("configuration"))
    mjm = mjcf.build_model(morph, cfg)
    ep = episode.make_episode(mjm, morph, cfg)
    if args.genome:
        g = _load_genome(args.genome, data, morph.num)
        if note:
            print(f"mtran simulate: {note}", file=sys.stderr)
    else:
        g = jax.tree.map(lambda x: x[0], genome.population(jax.random.PRNGKey(args.seed or 0), 1, morph.num, cfg))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise MtranError(f"--out {out}: cannot create ({e.strerror})") from None
    metrics, traj = simulate.run(mjm, ep, g)
    doc = {k: float(np.asarray(getattr(metrics, k))) for k in metrics._fields}
    doc["speed_cm_s"] = analysis.speed_cm_s(traj.com, ep.seconds) if doc["valid"] else float("nan")
    doc["robustness"] = _robustness(mjm, ep, g, cfg, data.get("seed", 0) if isinstance(data.get("seed"), int) else 0)
    (out / "metrics.json").write_text(json_text(doc, indent=1))  # a failed episode's terms: null
    names = morph.joint_names()
    header = [
        "time_s",
        *[f"{n}_angle" for n in names],
        *[f"{n}_output" for n in names],
        *[f"{n}_torque" for n in names],
        "com_x",
        "com_y",
        "com_z",
    ]
    rows = np.column_stack([traj.time, traj.angles, traj.output, traj.torque, traj.com[1:]])
    np.savetxt(out / "trajectory.csv", rows, delimiter=",", header=",".join(header), comments="", fmt="%.6g")
    analysis.plot_trajectory(out / "trajectory.png", traj, names, f"{morph.name}")
    if not args.no_video:
        from . import render

        say = lambda s: print(f"mtran simulate: {s}", file=sys.stderr)  # noqa: E731
        render.video(mjm, traj.qpos[::4], out / "video.mp4", fps=17, say=say)
    print(json_text(doc))
    if not doc["valid"]:  # its files are written all the same: the trajectory shows where it went wrong
        print(
            "mtran simulate: error: the episode failed (non-finite physics, or past episode.com_height_limit or "
            f"episode.speed_limit): fitness {doc['fitness']:g}; its trajectory is in {out}",
            file=sys.stderr,
        )
        return 1
    return 0


def _robustness(mjm, ep, g, cfg, seed: int) -> dict | None:
    """The gait's robustness record on the cpu backend (the worlds of the run's seed, ``robustness``)."""
    import jax
    import numpy as np

    from . import robustness
    from .cpu_backend import CpuBackend

    sim = CpuBackend(mjm, ep)
    try:
        records = robustness.judge(sim, jax.tree.map(lambda x: np.asarray(x)[None], g), [seed], cfg, mjm, ep)
    finally:
        sim.close()
    if records:
        print(f"mtran simulate: robustness: {robustness.line(records[0])}", file=sys.stderr)
    return records[0] if records else None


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
    from .settings import typed

    return typed(_settings(args)).run.backend


SETTING_OPTIONS = ("set", "settings", "population", "seed", "paper", "seconds", "terrain")  # on resume: checked


def _resume(args, log):
    from . import runfolder, runner

    if args.force or (args.out is not None and Path(args.out).resolve() != Path(args.resume).resolve()):
        raise MtranError(f"--resume {args.resume}: a resumed run stays in its folder; drop --out and --force")
    cfg = None
    if any(getattr(args, o) not in (None, False, []) for o in SETTING_OPTIONS):
        if why := runfolder.not_a_run(Path(args.resume)):
            raise MtranError(f"--resume {args.resume}: {why}")
        from . import settings as S

        saved = read_json(Path(args.resume) / "config.json")["settings"]
        frozen = S.load(saved=saved, source=f"--resume {args.resume}: config.json")
        cfg = _settings(args, frozen)  # the run's own settings, with what the user changed on top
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
    from . import runner, settings
    from .morphology import load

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
    cfg = _settings(args)
    load(config)  # a bad configuration fails before anything is written
    return runner.evolve(
        config,
        args.out or f"runs/{Path(str(config)).stem}",
        cfg,
        seeds=parse_seeds(args.seeds) if args.seeds is not None else None,
        backend=runner.pick_backend(args.backend or settings.typed(cfg).run.backend, args.deterministic),
        optimizer=args.optimizer,
        force=args.force,
        progress=not args.quiet,
        log=log,
        time_limit=args.time_limit,
        signals=args.signals,
        video=not args.no_video,
        live=(args.log,) if args.log else (),
    )


def cmd_info(args) -> int:
    from . import info

    print("\n".join(info.lines()))
    return 0


def _go_on(out: Path) -> str:
    """How a stopped run goes on: the resume command (shell-quoted, to paste back), or the same again."""
    import shlex

    if (out / "config.json").exists():
        return f"resume with mtran evolve --resume {shlex.quote(str(out))}"
    return "run the same command again"


def cmd_evolve(args) -> int:
    from . import distributed, runner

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
    args.signals.say = lambda s: log(f"mtran evolve: {s}")
    args.signals.on_abort.append(lambda: print(f"mtran evolve: stopped at once: {_go_on(out)}", file=sys.stderr))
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
    from .fitness import WORST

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

    from .backends import WARP_NOT_REPEATABLE, warp_available

    name = _intended_backend(args)
    if name == "warp" and args.deterministic:
        raise MtranError(WARP_NOT_REPEATABLE)
    warp = name == "warp" or (name == "auto" and not args.deterministic and warp_available() and _env.gpu_likely())
    if args.deterministic or (not warp and os.environ.get("MTRAN_DETERMINISTIC", "1") != "0"):
        _env.set_deterministic(True)
    elif warp:
        _env.set_deterministic(False)
    return warp


def cmd_compare(args) -> int:
    from .compare import compare

    doc = compare(args.runs, args.out)
    print(Path(args.out) / "compare.md")
    print(json.dumps(doc["best_fitness"]))
    return 0


def cmd_bench(args) -> int:
    from .bench import main as bench

    bench(args.rest)  # its errors: mtran bench's
    return 0


def settings_help() -> str:
    return (
        "a JSON settings file (namespaced keys), a run's config.json or best.json, or a shipped preset: "
        + ", ".join(presets())
    )


def _common(p, settings=True):
    if settings:
        p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a setting, e.g. cpg.k=8")
        p.add_argument("--settings", metavar="FILE", help=settings_help())
        p.add_argument("--terrain", choices=CHOICES["physics.terrain"])


def _evolve_parser(p) -> None:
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
    _common(p)
    p.set_defaults(func=cmd_evolve)


def parser() -> argparse.ArgumentParser:
    ap = Parser(prog="mtran", description="Automatic locomotion design for M-TRAN II modular robots.")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=Parser)
    p = sub.add_parser("validate", help="check a configuration")
    p.add_argument("config", help="preset name or configuration file")
    _common(p)
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser("show", help="summary and picture of a configuration")
    p.add_argument("config")
    p.add_argument("--out", metavar="PICTURE.png")
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=360)
    _common(p)
    p.set_defaults(func=cmd_show)
    p = sub.add_parser("export-mjcf", help="write the MJCF of a configuration")
    p.add_argument("config")
    p.add_argument("--out", required=True, metavar="model.xml")
    _common(p)
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("simulate", help="one episode: metrics, trajectory, plot, video")
    p.add_argument("config", nargs="?", help="preset or file (default: the structure a --genome best.json names)")
    p.add_argument(
        "--genome",
        metavar="FILE",
        help="a genome JSON, a run's best.json or its folder (replayed under its run's settings)",
    )
    p.add_argument("--seed", type=seed, help="random genome seed (without --genome)")
    p.add_argument("--seconds", type=float)
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--no-video", action="store_true")
    _common(p)
    p.set_defaults(func=cmd_simulate)
    _evolve_parser(sub.add_parser("evolve", help="evolve a CPG network (the main job)"))
    p = sub.add_parser("compare", help="many runs in one plot and one table (run folders or a --seeds folder)")
    p.add_argument("runs", nargs="+", metavar="RUN_DIR")
    p.add_argument("--out", required=True, metavar="DIR")
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser("info", help="JAX's devices, the backends that run here and the one auto picks, caches")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("bench", help="throughput benchmark (benchmarks/throughput.py options)", add_help=False)
    p.add_argument("rest", nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_bench)
    return ap


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["bench"]:  # everything after it is throughput.py's (argparse's REMAINDER drops leading options)
        args = argparse.Namespace(cmd="bench", func=cmd_bench, rest=argv[1:])
    else:
        args = parser().parse_args(argv)
    from .signals import Interrupts, Signals

    # Ctrl-C and SIGTERM: for evolve only a flag from here on (JAX and XLA load later), for the other
    # commands a KeyboardInterrupt (nothing of theirs needs a checkpoint)
    args.signals = Signals() if args.cmd == "evolve" else Interrupts()
    try:
        if args.cmd != "compare" and (line := _env.environment_line()):  # JAX or XLA would refuse them later
            raise MtranError(line)
        if args.cmd in ("validate", "show", "export-mjcf", "simulate"):  # MuJoCo C only: leave any GPU alone
            from .runner import cpu_only

            cpu_only()
        return args.func(args)
    except KeyboardInterrupt:
        print(f"mtran {args.cmd}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        if (line := bad_input(e)) is None:
            raise
        print(f"mtran {args.cmd}: error: {line}", file=sys.stderr)
        return 2
    finally:
        args.signals.restore()


if __name__ == "__main__":
    sys.exit(main())
