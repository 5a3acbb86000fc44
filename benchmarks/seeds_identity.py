"""Does a run inside a batch of seeds equal the same seed run alone?

Evolves ``--seeds`` together and each alone, and prints per seed whether the per-generation
metrics are identical, and the largest relative difference (XLA may reorder float sums with
the batch size on ``mjx``).

  python benchmarks/seeds_identity.py --backend mjx --out identity.json
"""

from __future__ import annotations

import mtran_jax  # noqa: F401  (process defaults first)
from mtran_jax import backends, evolve
from mtran_jax.cli import Parser, output_file, script
from mtran_jax.cli.bench import run_settings
from mtran_jax.jsonfile import json_text
from mtran_jax.run import runner

FIELDS = ("best", "mean", "length", "width", "loss", "frequency")


def main(argv=None) -> dict:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="two_module")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--population", type=int, default=8)
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=0.45)
    ap.add_argument("--backend", default="mjx", choices=backends.CHOICES)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    cfg = run_settings(args.population, args.generations, args.seconds)
    batch = runner.finished(evolve(args.config, None, cfg, seeds=args.seeds, backend=args.backend, outputs=False))
    rows = []
    for k, seed in enumerate(args.seeds):
        alone = runner.finished(evolve(args.config, None, cfg, seeds=[seed], backend=args.backend, outputs=False))
        alone = alone.history[0]
        pairs = list(zip(batch.history[k], alone, strict=True))
        rel = max(abs(a[f] - b[f]) / max(1.0, abs(b[f])) for a, b in pairs for f in FIELDS)
        same = all(a[f] == b[f] for a, b in pairs for f in FIELDS)
        rows.append({"seed": seed, "identical": same, "max_relative_difference": rel})
        print(json_text(rows[-1]), flush=True)
    doc = {"config": args.config, "backend": args.backend, "settings": vars(args), "rows": rows}
    if args.out:
        with open(output_file(args.out), "w") as f:
            f.write(json_text(doc, indent=1))
    return doc


if __name__ == "__main__":
    script(main)
