"""Throughput against population from throughput.py JSON files (one line per config/backend, merged over files).

python benchmarks/plot_throughput.py benchmarks/results/h100_2026-12-12/four_legged.json --out PNG
"""

from __future__ import annotations

import json
from pathlib import Path

from mtran_jax.cli import Parser


def main(argv=None):
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--backends", nargs="+", default=["mjx"], help="which sides to plot (mjx, cpu)")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # one line per config and backend across all the files (a point measured twice: the first file's)
    series: dict[tuple[str, str], dict[int, float]] = {}
    devices = []
    for f in args.files:
        d = json.loads(f.read_text())
        devices.append(d["host"]["device"])
        extra = " ".join(d.get("settings", []))  # a lever's rows are their own line
        for r in d["rows"]:
            for backend in args.backends:
                if "steps_per_s" in r.get(backend, {}):
                    key = (f"{r['config']} {extra}".strip(), backend)
                    series.setdefault(key, {}).setdefault(r["population"], r[backend]["steps_per_s"])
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
    fig.savefig(args.out)
    plt.close(fig)


if __name__ == "__main__":
    main()
