"""Cost model: seconds per generation against population and against the number of modules
(a straight chain of 2 ... 18 modules, like the thread). Writes JSON and a PNG.

  python benchmarks/cost_model.py --modules 2 4 8 12 18 --pops 40 --backends cpu --out DIR
  python benchmarks/cost_model.py --merge A/cost_model.json B/log.txt ... --out DIR   (plot only)

``--merge`` draws the points of earlier runs (their cost_model.json, or the JSON lines a run printed into a
log) in one plot, a point given twice taken from the first file; it times nothing.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import jax

import mtran_jax  # noqa: F401
from mtran_jax import settings
from mtran_jax.cli import Parser, at_least, bench, script
from mtran_jax.errors import MtranError
from mtran_jax.jsonfile import json_text, read_json
from mtran_jax.model import episode, genome
from mtran_jax.robot import mjcf, morphology


def chain(n: int) -> morphology.Morphology:
    mods = [{"name": f"m{i}", "active": [2 * i, 0, 0], "passive": [2 * i + 1, 0, 0], "axis": "y"} for i in range(n)]
    return morphology.parse({"name": f"chain_{n}", "modules": mods})


def plot(path: Path, rows: list[dict], device: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
    for backend in sorted({r["backend"] for r in rows}):
        for pop in sorted({r["population"] for r in rows}):
            sel = [r for r in rows if r["backend"] == backend and r["population"] == pop]
            ax.plot(
                [r["modules"] for r in sel],
                [r["s_per_generation_15s"] for r in sel],
                "o-",
                label=f"{backend}, population {pop}",
            )
    ax.set_xlabel("modules in a chain")
    ax.set_ylabel("s per generation (15 s episodes)")
    ax.set_title(f"cost model ({device})", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _json_lines(path: Path) -> list:
    """The lines of a log that are JSON (progress and warnings skipped)."""
    try:
        text = path.read_text()
    except OSError as e:
        raise MtranError(f"{path}: cannot read ({e.strerror})") from None
    out = []
    for t in text.splitlines():
        try:
            out.append(json.loads(t))
        except json.JSONDecodeError:
            continue
    return out


def read_rows(path: Path) -> tuple[list[dict], str | None]:
    """A run's rows and its device: from its cost_model.json, or from the JSON lines it printed (a log)."""
    doc = read_json(path) if path.suffix == ".json" else {"rows": _json_lines(path)}
    host = doc.get("host") if isinstance(doc, dict) else None
    device = f"{host['device']}, {host['cores']} cores" if host else None
    rows = doc.get("rows", []) if isinstance(doc, dict) else []
    return [r for r in rows if isinstance(r, dict) and {"modules", "backend"} <= set(r)], device  # not throughput's


def merge(paths: list[Path]) -> tuple[list[dict], list[str]]:
    rows, devices = {}, []
    for p in paths:
        got, device = read_rows(p)
        if not got:
            raise MtranError(f"{p}: no cost-model rows (modules, population, backend)")
        devices += [device] if device else []
        for r in got:
            rows.setdefault((r["modules"], r["population"], r["backend"]), r)
    return [rows[k] for k in sorted(rows)], devices


def main(argv=None):
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--modules", nargs="+", type=at_least(1), default=[2, 4, 8, 12, 18])
    ap.add_argument("--pops", nargs="+", type=at_least(1), default=[40])
    ap.add_argument("--backends", nargs="+", default=["cpu"], choices=["cpu", "mjx"])
    ap.add_argument("--seconds", type=float, default=1.5)
    ap.add_argument("--out", type=Path, default=Path("runs/cost_model"))
    ap.add_argument("--merge", nargs="+", type=Path, default=None, metavar="FILE", help="plot earlier runs' points")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.merge:
        rows, devices = merge(args.merge)
        plot(args.out / "cost_model.png", rows, ", ".join(sorted(set(devices))) or "merged runs")
        return rows
    cfg = settings.override(settings.defaults(), {"episode.seconds": args.seconds})
    host = bench.host_info()
    rows = []
    for n in args.modules:
        morph = chain(n)
        mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
        ep = episode.make_episode(mjm, morph, cfg)
        for pop_size in args.pops:
            pop = genome.population(jax.random.PRNGKey(0), pop_size, morph.num, cfg)
            for backend in args.backends:
                if backend == "cpu":
                    r = bench.time_cpu(mjm, ep, pop, os.cpu_count())
                else:
                    r = bench.time_mjx(mjm, ep, pop, 2)
                steps = pop_size * ep.n_ctrl * ep.n_sub
                rows.append(
                    {
                        "modules": n,
                        "population": pop_size,
                        "backend": backend,
                        "run_s": r["run_s"],
                        "steps_per_s": steps / r["run_s"],
                        "s_per_generation_15s": r["run_s"] * 15 / args.seconds,
                        "compile_s": r.get("compile_s"),  # MJX only: lower + compile of the episode
                    }
                )
                print(json_text(rows[-1]), flush=True)
                (args.out / "cost_model.json").write_text(  # after each row, so a cut run keeps its points
                    json_text({"host": host, "seconds_timed": args.seconds, "rows": rows}, indent=1)
                )
    plot(args.out / "cost_model.png", rows, f"{host['device']}, {host['cores']} cores")


if __name__ == "__main__":
    script(main)
