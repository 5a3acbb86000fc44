"""Many runs at once: the run folders given (a ``--seeds`` folder counts as its ``seed_<S>`` runs) in
one plot of best fitness per generation (median and spread over the runs) and one summary table
(markdown and JSON)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MtranError
from ..jsonfile import json_text, read_json
from .folder import read_history


def runs(folders: list[str | Path]) -> list[Path]:
    """The run folders: each given folder with a metrics.jsonl, or the seed_<S> folders inside it."""
    out = []
    for f in map(Path, folders):
        if (f / "metrics.jsonl").exists():
            out.append(f)
        elif sorted(f.glob("seed_*/metrics.jsonl")):
            out += [p.parent for p in sorted(f.glob("seed_*/metrics.jsonl"))]
        else:
            raise MtranError(f"{f}: not a run folder (no metrics.jsonl, no seed_*/metrics.jsonl)")
    seen = {}
    for p in out:  # a run given twice (or inside a --seeds folder also given) would count twice
        if (same := seen.setdefault(p.resolve(), p)) is not p:
            raise MtranError(f"{p}: given twice" + (f" (also as {same})" if str(same) != str(p) else ""))
    return out


def history(run: Path) -> list[dict]:
    rows = read_history(run / "metrics.jsonl")
    if not rows:
        raise MtranError(f"{run / 'metrics.jsonl'}: no generation yet")
    return rows


def summary(run: Path, rows: list[dict]) -> dict:
    best = max(rows, key=lambda r: r["best"])
    doc = {"run": str(run), "generations": len(rows), "best_fitness": best["best"], "at_generation": best["generation"]}
    doc |= {"speed_cm_s": 100 * best["speed"], "frequency_hz": best["frequency"], "final_mean": rows[-1]["mean"]}
    if (run / "best.json").exists():
        b = read_json(run / "best.json")
        doc["replay_cpu_fitness"] = (b.get("replay_cpu") or {}).get("fitness")
        rec = b.get("robustness") or {}  # runs of earlier versions have none
        doc |= {"robust_median": rec.get("median"), "robust_share": rec.get("share")}
    return doc


def compare(folders: list[str | Path], out: str | Path) -> dict:
    """Writes ``compare.png``, ``compare.md`` and ``compare.json`` into ``out``; returns the JSON."""
    paths = runs(folders)
    hists = [history(p) for p in paths]
    rows = [summary(p, h) for p, h in zip(paths, hists, strict=True)]
    n = max(len(h) for h in hists)
    best = np.full((len(hists), n), np.nan)
    for i, h in enumerate(hists):  # a run that stopped early keeps its last best
        b = np.maximum.accumulate([r["best"] for r in h])
        best[i, : len(b)], best[i, len(b) :] = b, b[-1]
    fit = np.array([r["best_fitness"] for r in rows])
    doc = {
        "runs": rows,
        "best_fitness": {"median": float(np.median(fit)), "min": float(fit.min()), "max": float(fit.max())},
        "median_best_per_generation": np.median(best, axis=0).tolist(),
    }
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json_text(doc, indent=1))
    lines = ["| run | generations | best fitness | fresh worlds: median (share) | at | cm/s | Hz | final mean |"]
    lines += ["|---|---|---|---|---|---|---|---|"]
    lines += [
        f"| {r['run']} | {r['generations']} | {r['best_fitness']:.1f} | {_robust(r)} | {r['at_generation']} | "
        f"{r['speed_cm_s']:.1f} | {r['frequency_hz']:.2f} | {r['final_mean']:.1f} |"
        for r in rows
    ]
    lines.append(
        f"\nBest fitness over {len(rows)} runs: median {np.median(fit):.1f}, range {fit.min():.1f} - {fit.max():.1f}"
    )
    (out / "compare.md").write_text("\n".join(lines) + "\n")
    _plot(out / "compare.png", best)
    return doc


def _robust(row: dict) -> str:
    if row.get("robust_median") is None:
        return "-"
    share = row.get("robust_share")
    return f"{row['robust_median']:.1f} ({'-' if share is None else f'{100 * share:.0f}%'})"


def _plot(path: Path, best: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = np.arange(1, best.shape[1] + 1)
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    ax.fill_between(g, best.min(0), best.max(0), alpha=0.2, label="range over runs")
    ax.fill_between(g, *np.percentile(best, [25, 75], axis=0), alpha=0.35, label="interquartile")
    ax.plot(g, np.median(best, axis=0), lw=1.5, label="median")
    ax.set_xlabel("generation")
    ax.set_ylabel("best fitness so far (eq. 7)")
    ax.set_title(f"{len(best)} runs")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
