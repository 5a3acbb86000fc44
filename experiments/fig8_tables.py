"""Fig. 8, Tables II and IV: the GA on all six configurations (a)-(f), several seeds each.

For each configuration, ``--seeds`` runs evolve together in one batch (``mtran evolve --seeds``);
the script plots the fitness curves (mean and spread over seeds), and tabulates the best gait's
oscillation frequency (Table II) and speed (Table IV, simulation column) beside the paper's, with
the paper's claims checked: every configuration moves, the wheel (d) has the best fitness.
Each row also lists every seed's best generation (fitness, Hz, cm/s) and carries the best gait
(its best.json), so the JSON alone replays it.

  python experiments/fig8_tables.py --out runs/fig8 [--paper] [--seeds 0-4]
  python experiments/fig8_tables.py --population 20 --generations 15 --seconds 8   # reduced

A configuration whose folder already holds a run continues it (``--fresh`` starts over);
``--time-limit`` stops the whole script, checkpointed, before that many seconds of wall time, so
a long evolution runs in chunks (the same command again continues it; the tables come when
every configuration has all its generations).
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import backends, evolve, settings
from mtran_jax.cli import Parser, parse_seeds, script, settings_help
from mtran_jax.errors import MtranError
from mtran_jax.jsonfile import json_text
from mtran_jax.model import genome
from mtran_jax.run import runner

CONFIGS = {  # preset: (paper label, Table II Hz, Table IV simulation cm/s)
    "four_legged": ("(a)", 1.15, 23.0),
    "h_shaped": ("(b)", 1.11, 6.8),
    "six_legged": ("(c)", 1.06, 19.0),
    "wheel": ("(d)", 1.27, 49.3),
    "thread": ("(e)", 1.23, 7.9),
    "four_legged_b": ("(f)", 1.21, 6.7),
}


def plot(path: Path, results: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    for name, hist in results.items():
        best = np.array([[h["best"] for h in run] for run in hist])
        g = np.arange(1, best.shape[1] + 1)
        line = ax.plot(g, best.mean(0), label=f"{CONFIGS[name][0]} {name}")[0]
        ax.fill_between(g, best.min(0), best.max(0), color=line.get_color(), alpha=0.2)
    ax.set_xlabel("generation")
    ax.set_ylabel("best fitness (eq. 7): mean, range over seeds")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None):
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/fig8"))
    ap.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--population", type=int, default=150)
    ap.add_argument("--generations", type=int, default=150)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--backend", default="auto", choices=backends.CHOICES)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--settings", default=None, help=settings_help())
    ap.add_argument("--fresh", action="store_true", help="replace runs already in --out instead of continuing them")
    ap.add_argument("--time-limit", type=float, default=None, metavar="SECONDS", help="wall time of this call")
    args = ap.parse_args(argv)
    started = time.time()
    args.out.mkdir(parents=True, exist_ok=True)
    pairs = [
        f"ga.population={args.population}",
        f"ga.generations={args.generations}",
        f"episode.seconds={args.seconds}",
        *args.set,
    ]
    cfg = settings.override(settings.load(args.settings), pairs)
    seeds = parse_seeds(args.seeds)
    results, rows = {}, []
    if args.backend == "cpu":
        runner.cpu_only()
    backend = backends.pick(args.backend)
    for name in args.configs:
        folder = args.out / name
        left = None if args.time_limit is None else args.time_limit - (time.time() - started)
        if left is not None and left <= 0:
            print(f"{name}: time limit before it started; run the same command to go on")
            return
        if (folder / "config.json").exists() and not args.fresh:
            given = None if args.backend == "auto" else backend  # auto: the backend the run was started on
            try:
                r = evolve(resume=folder, cfg=cfg, seeds=seeds, backend=given, outputs=False, time_limit=left)
            except MtranError as e:
                raise MtranError(f"{e} (--fresh starts it over)") from None
        else:
            r = evolve(name, folder, cfg, seeds=seeds, backend=backend, force=True, outputs=False, time_limit=left)
        runner.finished(r)
        if any(s.startswith("time limit") for s in r.stopped):
            done = min(len(h) for h in r.history)
            print(f"{name}: time limit at generation {done} of {args.generations}; run the same command to go on")
            return
        results[name] = r.history
        finals = [run[-1] for run in r.history]
        best_run = int(np.argmax([b["fitness"] for b in r.best]))
        found = max(r.history[best_run], key=lambda h: h["best"])
        label, hz, cms = CONFIGS[name]
        g = jax.tree.map(np.asarray, r.best[best_run]["genome"])
        doc = {
            "configuration": name,
            "seed": seeds[best_run],
            "fitness": r.best[best_run]["fitness"],
            "genome": genome.to_json(g),
            "settings": cfg,
        }
        (args.out / name / "best.json").write_text(json_text(doc))
        per_seed = [max(run, key=lambda h: h["best"]) for run in r.history]  # each seed's best generation
        rows.append(
            {
                "config": name,
                "paper": label,
                "best_fitness": r.best[best_run]["fitness"],
                "mean_final_best": float(np.mean([f["best"] for f in finals])),
                "frequency_hz": found["frequency"],
                "paper_frequency_hz": hz,
                "speed_cm_s": 100 * found["speed"],
                "paper_speed_cm_s": cms,
                "seeds": seeds,
                "seed_best_fitness": [h["best"] for h in per_seed],
                "seed_frequency_hz": [h["frequency"] for h in per_seed],
                "seed_speed_cm_s": [100 * h["speed"] for h in per_seed],
                "best": doc,
            }
        )
        print(json_text({k: v for k, v in rows[-1].items() if k != "best"}), flush=True)
    plot(args.out / "fig8_fitness.png", results)
    doc = {"settings_preset": args.settings, "settings": pairs, "backend": args.backend, "rows": rows}
    wheel_best = max(rows, key=lambda r: r["best_fitness"])["config"] == "wheel" if "wheel" in args.configs else None
    doc["claims"] = {
        "every configuration moves (best speed > 1 cm/s)": all(r["speed_cm_s"] > 1 for r in rows),
        "the wheel has the best fitness": wheel_best,
    }
    measured = sorted(rows, key=lambda r: -r["speed_cm_s"])
    paper = sorted(rows, key=lambda r: -r["paper_speed_cm_s"])
    doc["claims"]["same speed order as Table IV"] = [r["config"] for r in measured] == [r["config"] for r in paper]
    (args.out / "fig8_tables.json").write_text(json_text(doc, indent=1))
    lines = [
        "| config | best fitness | frequency (Hz) | Table II (Hz) | speed (cm/s) | Table IV (cm/s) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['paper']} {r['config']} | {r['best_fitness']:.1f} | {r['frequency_hz']:.2f} | "
            f"{r['paper_frequency_hz']:.2f} | {r['speed_cm_s']:.1f} | {r['paper_speed_cm_s']:.1f} |"
        )
    lines += ["", *(f"- {k}: {v}" for k, v in doc["claims"].items())]
    (args.out / "fig8_tables.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    script(main)
