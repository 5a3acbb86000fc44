"""The ``mtran`` command: validate, show, export-mjcf, simulate, evolve, compare, info, bench.

Bad input ends with one line on stderr naming what is wrong and a non-zero exit.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .. import _env
from ..errors import MtranError
from .evolve import evolve_parser
from .options import common
from .parser import Parser, seed
from .script import bad_input
from .simulate import cmd_simulate
from .structure import cmd_export, cmd_show, cmd_validate


def cmd_info(args) -> int:
    from . import info

    print("\n".join(info.lines()))
    return 0


def cmd_compare(args) -> int:
    from ..run.compare import compare

    doc = compare(args.runs, args.out)
    print(Path(args.out) / "compare.md")
    print(json.dumps(doc["best_fitness"]))
    return 0


def cmd_bench(args) -> int:
    from .bench import main as bench

    bench(args.rest)  # its errors: mtran bench's
    return 0


def parser() -> argparse.ArgumentParser:
    ap = Parser(prog="mtran", description="Automatic locomotion design for M-TRAN II modular robots.")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=Parser)
    p = sub.add_parser("validate", help="check a configuration")
    p.add_argument("config", help="preset name or configuration file")
    common(p)
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser("show", help="summary and picture of a configuration")
    p.add_argument("config")
    p.add_argument("--out", metavar="PICTURE.png")
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=360)
    common(p)
    p.set_defaults(func=cmd_show)
    p = sub.add_parser("export-mjcf", help="write the MJCF of a configuration")
    p.add_argument("config")
    p.add_argument("--out", required=True, metavar="model.xml")
    common(p)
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
    common(p)
    p.set_defaults(func=cmd_simulate)
    evolve_parser(sub.add_parser("evolve", help="evolve a CPG network (the main job)"))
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
    from ..run.signals import Interrupts, Signals

    # Ctrl-C and SIGTERM: for evolve only a flag from here on (JAX and XLA load later), for the other
    # commands a KeyboardInterrupt (nothing of theirs needs a checkpoint)
    args.signals = Signals() if args.cmd == "evolve" else Interrupts()
    try:
        if args.cmd != "compare" and (line := _env.environment_line()):  # JAX or XLA would refuse them later
            raise MtranError(line)
        if args.cmd in ("validate", "show", "export-mjcf", "simulate"):  # MuJoCo C only: leave any GPU alone
            from ..run.runner import cpu_only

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
    raise SystemExit(main())
