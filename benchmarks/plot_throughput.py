"""Throughput against population from throughput.py JSON files (one line per config/backend, merged over files).

python benchmarks/plot_throughput.py bench.json --out PNG [--table MD]

``--table`` also writes the merged points as a markdown grid (one row per config and backend, one column
per population, "-" where no file has the point), so the tables of docs/benchmarks.md come from the same files.
"""

from __future__ import annotations

from pathlib import Path

from mtran_jax.cli import Parser, output_file, script
from mtran_jax.jsonfile import read_json


def main(argv=None):
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--table", type=Path, default=None, help="also write the points as a markdown grid here")
    ap.add_argument("--backends", nargs="+", default=["mjx"], help="which sides to plot (mjx, cpu)")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series, devices = merge(args.files, args.backends)
    if args.table:
        args.table.write_text(grid(series))
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
    configs = sorted({c for c, _ in series})
    for (config, backend), pts in sorted(series.items()):
        x, y = zip(*sorted(pts.items()), strict=True)
        style = "o-" if backend == "mjx" else "s--"
        ax.plot(x, y, style, color=f"C{configs.index(config)}", label=f"{config}, {backend}")
    device = ", ".join(sorted(set(devices)))
    ax.set_xscale("log")
    ax.set_xlabel("population (batch)")
    ax.set_ylabel("physics steps / s")
    ax.set_title(device, fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(output_file(args.out))
    plt.close(fig)


def merge(files: list[Path], backends: list[str]) -> tuple[dict[tuple[str, str], dict[int, float]], list[str]]:
    """Steps/s by (config, backend) and population across ``files`` (a point measured twice: the first file's)."""
    series: dict[tuple[str, str], dict[int, float]] = {}
    devices = []
    for f in files:
        d = read_json(f)
        devices.append(d["host"]["device"])
        extra = " ".join(d.get("settings", []))  # a lever's rows are their own line
        for r in d["rows"]:
            for backend in backends:
                if "steps_per_s" in r.get(backend, {}):
                    key = (f"{r['config']} {extra}".strip(), backend)
                    series.setdefault(key, {}).setdefault(r["population"], r[backend]["steps_per_s"])
    return series, devices


def grid(series: dict[tuple[str, str], dict[int, float]]) -> str:
    """The merged points as a markdown table: physics steps/s, one row per config and backend."""
    pops = sorted({n for pts in series.values() for n in pts})
    lines = ["| config | backend | " + " | ".join(f"{n:,}" for n in pops) + " |", "|---|---|" + "---|" * len(pops)]
    for (config, backend), pts in sorted(series.items()):
        cells = [f"{pts[n]:,.0f}" if n in pts else "-" for n in pops]
        lines.append(f"| {config} | {backend} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    script(main)
