"""§V-A and §V-B: the GA with a mirror-symmetric network, and with connections only between
neighbouring modules, against the free (global) GA on the same seeds, for configuration (a).

  python experiments/network_variants.py --out runs/network_variants [--paper sizes]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import backends, evolve, settings
from mtran_jax.cli import Parser, parse_seeds, script, settings_help
from mtran_jax.jsonfile import json_text
from mtran_jax.run import runner

VARIANTS = {"global (free)": {}, "symmetric (§V-A)": {"ga.symmetric": True}, "local (§V-B)": {"ga.network": "local"}}


def main(argv=None):
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/network_variants"))
    ap.add_argument("--config", default="four_legged")
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--population", type=int, default=150)
    ap.add_argument("--generations", type=int, default=150)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--backend", default="auto", choices=backends.CHOICES)
    ap.add_argument("--settings", default=None, help=settings_help())
    args = ap.parse_args(argv)
    if args.backend == "cpu":
        runner.cpu_only()
    args.out.mkdir(parents=True, exist_ok=True)
    seeds = parse_seeds(args.seeds)
    base = {"ga.population": args.population, "ga.generations": args.generations, "episode.seconds": args.seconds}
    rows = []
    for label, pairs in VARIANTS.items():
        cfg = settings.override(settings.load(args.settings), {**base, **pairs})
        name = label.split()[0]
        r = runner.finished(
            evolve(args.config, args.out / name, cfg, seeds=seeds, backend=args.backend, force=True, outputs=False)
        )
        best = [b["fitness"] for b in r.best]
        speeds = [100 * max(h, key=lambda x: x["best"])["speed"] for h in r.history]
        rows.append(
            {
                "variant": label,
                "best_fitness": best,
                "mean": float(np.mean(best)),
                "min": float(np.min(best)),
                "max": float(np.max(best)),
                "speed_cm_s": speeds,
            }
        )
        print(json_text(rows[-1]), flush=True)
    doc = {"config": args.config, "seeds": seeds, "settings_preset": args.settings, "settings": base, "rows": rows}
    (args.out / "network_variants.json").write_text(json_text(doc, indent=1))
    lines = ["| variant | best fitness per seed | mean | best speed per seed (cm/s) |", "|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['variant']} | {', '.join(f'{x:.1f}' for x in r['best_fitness'])} | {r['mean']:.1f} | "
            f"{', '.join(f'{x:.1f}' for x in r['speed_cm_s'])} |"
        )
    (args.out / "network_variants.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    script(main)
