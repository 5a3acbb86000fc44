"""Many runs at once: the run folders given (a ``--seeds`` folder counts as its ``seed_<S>`` runs) in
one plot of best fitness per generation (median and spread over the runs) and one summary table
(markdown and JSON)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MtranError
from ..jsonfile import json_text, read_json
from .folder import is_run, read_history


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


def about(run: Path) -> dict:
    """The run's structure and backend, from the config.json a run wrote (a ``--seeds`` run's is its
    batch folder's); None where there is none."""
    for folder in (run, run.parent) if run.name.startswith("seed_") else (run,):
        if is_run(folder):
            c = read_json(folder / "config.json")
            conf = c["configuration"]
            name = conf.get("name") if isinstance(conf, dict) else conf
            return {"structure": name if isinstance(name, str) else None, "backend": str(c["backend"])}
    return {"structure": None, "backend": None}


def summary(run: Path, rows: list[dict]) -> dict:
    best = max(rows, key=lambda r: r["best"])
    doc = {"run": str(run), **about(run), "generations": len(rows)}
    doc |= {"best_fitness": best["best"], "at_generation": best["generation"]}
    doc |= {"speed_cm_s": 100 * best["speed"], "frequency_hz": best["frequency"], "final_mean": rows[-1]["mean"]}
    if (run / "best.json").exists():
        from ..analysis import robustness  # with JAX: only where there is a record to read

        b = read_json(run / "best.json")
        doc["replay_cpu_fitness"] = (b.get("replay_cpu") or {}).get("fitness")
        rec = b.get("robustness") or {}  # runs of earlier versions have none
        doc |= {"robust_median": rec.get("median"), "robust_share": rec.get("share")}
        doc["robust_share_interval"] = robustness.share_interval(rec)
    return doc


COLUMNS = ("run", "structure", "backend", "generations", "best fitness", "fresh worlds: median (share; interval)")
COLUMNS += ("at", "cm/s", "Hz", "final mean")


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
    structures = sorted({r["structure"] or "-" for r in rows})  # "-": a run that names none
    by = {k: _spread([r["best_fitness"] for r in rows if (r["structure"] or "-") == k]) for k in structures}
    doc = {
        "runs": rows,
        "best_fitness": _spread(fit),
        "best_fitness_by_structure": by,  # eq. 7's scale is each structure's own: compare within one
        "median_best_per_generation": np.median(best, axis=0).tolist(),
    }
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json_text(doc, indent=1))
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += [
        f"| {r['run']} | {r['structure'] or '-'} | {r['backend'] or '-'} | {r['generations']} | "
        f"{r['best_fitness']:.1f} | {_robust(r)} | {r['at_generation']} | {r['speed_cm_s']:.1f} | "
        f"{r['frequency_hz']:.2f} | {r['final_mean']:.1f} |"
        for r in rows
    ]
    lines.append("")
    for k, v in by.items() if len(by) > 1 else [("", doc["best_fitness"])]:
        of = "" if not k else " of an unrecorded structure" if k == "-" else f" of {k}"
        runs_of = f"{v['runs']} run{'s' * (v['runs'] != 1)}{of}"
        lines.append(f"Best fitness over {runs_of}: median {v['median']:.1f}, range {v['min']:.1f} - {v['max']:.1f}")
    if len(by) > 1:
        lines.append(f"(runs of {len(by)} structures: the plot's median mixes them)")
    (out / "compare.md").write_text("\n".join(lines) + "\n")
    _plot(out / "compare.png", best, f"{len(rows)} runs" + (f" of {len(by)} structures" if len(by) > 1 else ""))
    return doc


def _spread(fit) -> dict:
    f = np.asarray(fit, float)
    return {"runs": int(f.size), "median": float(np.median(f)), "min": float(f.min()), "max": float(f.max())}


def _robust(row: dict) -> str:
    if row.get("robust_median") is None:
        return "-"
    from ..analysis import robustness

    share, shares = row.get("robust_share"), row.get("robust_share_interval")
    text = "-" if share is None else f"{100 * share:.0f}%"
    text += f"; {robustness.shares_words(shares)}" if shares else ""
    return f"{row['robust_median']:.1f} ({text})"


def _plot(path: Path, best: np.ndarray, title: str) -> None:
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
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
