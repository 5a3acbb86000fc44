"""Fit the unknown joint physics (motor no-load speed, joint viscous damping, gear-train Coulomb
friction, armature) to the paper's Fig. 5 cases (frequencies 0.55, 0.88, 0.95, 1.25 Hz; phases 0, pi,
2 pi / 3), with a prior towards Table III and our defaults; every parameter set of a round is one
cpu-backend batch per case (``mtran_jax.identify``). Writes the fit (JSON, markdown), a plot of the four
frequencies against each parameter around the fit, and with ``--preset NAME`` a settings preset.

  python experiments/fig5_fit.py --out runs/fig5_fit --preset fig5_fit
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import settings
from mtran_jax.analysis import identify
from mtran_jax.cli import Parser, at_least, script, seed
from mtran_jax.jsonfile import json_text
from mtran_jax.run import runner


def sweeps(fit: identify.Fit, base, points: int = 7) -> dict:
    """One parameter at a time over its range, the others at the fit: frequencies (points, 4) each."""
    rows, spans = [], {}
    for i, n in enumerate(fit.names):
        p = identify.PARAMS[n]
        grid = np.geomspace(p.low, p.high, points) if p.log else np.linspace(p.low, p.high, points)
        spans[n] = grid
        for x in grid:
            v = fit.best.copy()
            v[i] = x
            rows.append(v)
    f, _ = identify.measure(np.array(rows), fit.names, base)
    return {n: (spans[n], f[i * points : (i + 1) * points]) for i, n in enumerate(fit.names)}


def figure(path: Path, fit: identify.Fit, sweep: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(sweep), figsize=(3.2 * len(sweep), 3.0), dpi=90, sharey=True)
    for ax, (n, (grid, f)) in zip(np.atleast_1d(axes), sweep.items(), strict=True):
        for c, (label, (target, _)) in enumerate(identify.PAPER.items()):
            line = ax.plot(grid, f[:, c], marker=".", lw=1, label=label)[0]
            ax.axhline(target, color=line.get_color(), lw=0.6, ls="--")
        ax.axvline(fit.best[fit.names.index(n)], color="k", lw=0.8)
        ax.set_xscale("log" if identify.PARAMS[n].log else "linear")
        ax.set_xlabel(identify.PARAMS[n].key)
    np.atleast_1d(axes)[0].set_ylabel("frequency (Hz); dashed: paper")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None) -> dict:
    runner.cpu_only()
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/fig5_fit"))
    ap.add_argument("--params", nargs="+", default=list(identify.PARAMS), choices=list(identify.PARAMS))
    ap.add_argument(
        "--rounds", nargs="+", type=at_least(1), default=[96, 48, 48], repeats=True, help="parameter sets per round"
    )
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--seed", type=seed, default=0)
    ap.add_argument("--prior-weight", type=float, default=0.01)
    ap.add_argument("--preset", default=None, help="also write mtran_jax/settings_presets/NAME.json")
    args = ap.parse_args(argv)
    base = settings.override(settings.defaults(), {"episode.seconds": args.seconds})
    fit = identify.fit(args.params, base, tuple(args.rounds), args.seed, prior_weight=args.prior_weight)
    i = int(np.argmin(fit.losses))
    f, err = fit.freqs[i], identify.phase_error(fit.phases[i : i + 1])[0]
    rows = [
        {
            "case": c,
            "frequency_hz": float(f[k]),
            "paper_hz": t,
            "rel_error": float((f[k] - t) / t),
            "phase_error_rad": float(err[k]),
        }
        for k, (c, (t, _)) in enumerate(identify.PAPER.items())
    ]
    best = {identify.PARAMS[n].key: float(x) for n, x in zip(fit.names, fit.best, strict=True)}
    doc = {
        "seconds": args.seconds,
        "rounds": args.rounds,
        "prior_weight": args.prior_weight,
        "evaluated": len(fit.losses),
        "best": best,
        "loss": float(fit.losses[i]),
        "cases": rows,
        "within_loss_x2": {identify.PARAMS[n].key: s for n, s in identify.constrained(fit).items()},
        "ranges": {p.key: [p.low, p.high] for p in identify.PARAMS.values()},
        "priors": {p.key: p.prior for p in identify.PARAMS.values()},
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "fig5_fit.json").write_text(json_text(doc, indent=1))
    figure(args.out / "fig5_fit.png", fit, sweeps(fit, base))
    lines = ["| case | frequency (Hz) | paper (Hz) | error | phase error (rad) |", "|---|---|---|---|---|"]
    lines += [
        f"| {r['case']} | {r['frequency_hz']:.2f} | {r['paper_hz']:.2f} | {100 * r['rel_error']:+.0f}% | "
        f"{r['phase_error_rad']:.2f} |"
        for r in rows
    ]
    lines += ["", "| parameter | fit | prior | span of the sets within 2x the best loss |", "|---|---|---|---|"]
    lines += [
        f"| {k} | {v:.4g} | {doc['priors'][k]:.4g} | "
        f"{doc['within_loss_x2'][k][0]:.4g} - {doc['within_loss_x2'][k][1]:.4g} |"
        for k, v in best.items()
    ]
    (args.out / "fig5_fit.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    if args.preset:
        tree: dict = {
            "_about": f"joint physics fitted to the paper's Fig. 5 cases (experiments/fig5_fit.py, {args.seconds:g} s)"
        }
        for k, v in best.items():
            ns, name = k.split(".")
            tree.setdefault(ns, {})[name] = round(v, 6)
        path = Path(str(resources.files("mtran_jax"))) / "settings_presets" / f"{args.preset}.json"
        path.write_text(json_text(tree, indent=1) + "\n")
        print(f"preset: {path}")
    return doc


if __name__ == "__main__":
    script(main)
