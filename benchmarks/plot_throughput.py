"""Throughput against population from throughput.py JSON files (one line per config/backend).

python benchmarks/plot_throughput.py benchmarks/results/h100_2026-12-12/four_legged.json --out PNG
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--backends", nargs="+", default=["mjx"], help="which sides to plot (mjx, cpu)")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=100)
    device = ""
    for f in args.files:
        d = json.loads(f.read_text())
        device = d["host"]["device"]
        for backend in args.backends:
            for config in sorted({r["config"] for r in d["rows"]}):
                pts = [
                    (r["population"], r[backend]["steps_per_s"])
                    for r in d["rows"]
                    if r["config"] == config and "steps_per_s" in r.get(backend, {})
                ]
                if pts:
                    x, y = zip(*sorted(pts), strict=True)
                    ax.plot(x, y, "o-", label=f"{config}, {backend}")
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
