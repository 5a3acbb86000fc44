"""Timestep convergence and speed-lever fidelity on genomes that really move.

Evaluates K evolved genomes (the survivors of a run, best first) on the CPU backend (MuJoCo C,
the same MJCF and solver settings as MJX) under several physics settings, and reports, per
setting, the median over genomes of the relative change of fitness and speed against a
reference. Rule used for defaults: a setting that moves either median by more than 2%
(timestep) or 5% (speed levers) is not a default.

  python experiments/physics_study.py --run RUN_DIR --top 8 --out runs/physics_study
  python experiments/physics_study.py --genomes top_genomes.json ...
"""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import settings
from mtran_jax.cli import Parser, at_least, fidelity, script
from mtran_jax.jsonfile import json_text
from mtran_jax.model.genome import Genome
from mtran_jax.robot import morphology
from mtran_jax.run import runner, runs

VARIANTS = {
    "timestep": [
        ("dt 5 ms (default)", {}),
        ("dt 2.5 ms", {"physics.timestep": 0.0025}),
        ("dt 1.25 ms", {"physics.timestep": 0.00125}),
        ("dt 7.5 ms", {"physics.timestep": 0.0075}),
    ],
    "levers": [
        ("default", {}),
        ("iterations 1, ls 4", {"physics.iterations": 1, "physics.ls_iterations": 4}),
        ("iterations 2, ls 4", {"physics.iterations": 2, "physics.ls_iterations": 4}),
        ("box blocks", {"physics.collision": "box"}),
        ("euler", {"physics.integrator": "euler"}),
        ("tree rooted at its centre", {"physics.root": "centre"}),
    ],
}


def top_genomes(run: Path, k: int) -> tuple[dict, Genome]:
    r = runs.load(run)
    pop = r.population(0)  # seed 0's population: survivors first, best first
    frozen = json.loads((run / "config.json").read_text())
    return frozen, Genome(jnp.asarray(pop.weights[:k]), jnp.asarray(pop.init[:k]))


def main(argv=None):
    runner.cpu_only()  # MuJoCo C only: this process keeps JAX off any GPU
    ap = Parser(description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--run", type=Path)
    src.add_argument("--genomes", type=Path, help="JSON written by a previous call (genomes + configuration)")
    ap.add_argument("--top", type=at_least(1), default=8)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--study", choices=list(VARIANTS), nargs="+", default=list(VARIANTS))
    ap.add_argument("--out", type=Path, default=Path("runs/physics_study"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.run:
        frozen, g = top_genomes(args.run, args.top)
        doc = {
            "configuration": frozen["configuration"],
            "weights": np.asarray(g.weights).tolist(),
            "init": np.asarray(g.init).tolist(),
            "settings": frozen["settings"],
        }
        (args.out / "genomes.json").write_text(json_text(doc))
        morph = morphology.parse(doc["configuration"])
    else:
        morph, doc, g = fidelity.load_genomes(args.genomes, args.top)
    base = settings.load(saved=doc.get("settings"))  # the run's own settings (older files: the defaults)
    result = {"seconds": args.seconds, "genomes": int(g.weights.shape[0]), "studies": {}}
    lines = []
    for study in args.study:
        rows = []
        ref = None
        for label, pairs in VARIANTS[study]:
            cfg = settings.override(base, {"episode.seconds": args.seconds, **pairs})
            r = fidelity.evaluate(morph, cfg, g, "cpu")
            if ref is None:
                ref = r
            row = {"setting": label, "pairs": pairs, **r, **fidelity.compare(ref, r)}
            rows.append(row)
            print(json_text({k: row[k] for k in row if k not in ("fitness", "speed")}), flush=True)
        result["studies"][study] = rows
        lines += [
            f"### {study} (reference: {rows[0]['setting']})",
            "",
            "| setting | median fitness | median speed (cm/s) | median rel. change fitness "
            "| median rel. change speed | valid |",
            "|---|---|---|---|---|---|",
        ]
        for row in rows:
            lines.append(
                f"| {row['setting']} | {row['median_fitness']:.1f} | {row['median_speed_cm_s']:.2f} | "
                f"{100 * row['median_rel_fitness_change']:.1f}% | {100 * row['median_rel_speed_change']:.1f}% | "
                f"{row['valid']}/{result['genomes']} |"
            )
        lines.append("")
    (args.out / "physics_study.json").write_text(json_text(result, indent=1))
    (args.out / "physics_study.md").write_text("\n".join(lines))
    print("\n".join(lines))
    jax.clear_caches()


if __name__ == "__main__":
    script(main)
