"""Many GA runs in one batch against the same runs one after the other.

Evolves ``--seeds`` runs together (``mtran evolve --seeds``; one batch of seeds x population) and
one run alone, each for ``--generations`` generations, and compares the steady time per
generation: speed-up = seeds x (time of one run) / (time of the batch). The first generation
holds the compilation and is reported apart. The sequential side is measured on one run and
multiplied by the number of seeds (the runs are the same program on the same shapes); said so in
the JSON.

  python benchmarks/seeds_batch.py --config four_legged --seeds 10 --generations 3 --out seeds.json
"""

from __future__ import annotations

import numpy as np

import mtran_jax  # noqa: F401  (process defaults first)
from mtran_jax import backends, evolve
from mtran_jax.cli import Parser, at_least, output_file, script
from mtran_jax.cli.bench import host_info, run_settings
from mtran_jax.jsonfile import json_text
from mtran_jax.run import runner


def timed(config: str, cfg, seeds: list[int], backend: str) -> dict:
    r = runner.finished(evolve(config, None, cfg, seeds=seeds, backend=backend, outputs=False))
    secs = [h["seconds"] for h in r.history[0]]
    steady = float(np.median(secs[1:])) if len(secs) > 1 else float(secs[0])
    return {"seeds": len(seeds), "first_generation_s": secs[0], "steady_s_per_generation": steady, "seconds": secs}


def main(argv=None) -> dict:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="four_legged")
    ap.add_argument("--seeds", type=at_least(1), default=10, help="number of runs in the batch")
    ap.add_argument("--population", type=int, default=150)
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=15.0, help="episode length")
    ap.add_argument("--backend", default="auto", choices=backends.CHOICES)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    cfg = run_settings(args.population, args.generations, args.seconds)
    one = timed(args.config, cfg, [0], args.backend)
    print(json_text({"one_run": one}), flush=True)
    batch = timed(args.config, cfg, list(range(args.seeds)), args.backend)
    sequential = args.seeds * one["steady_s_per_generation"]
    result = {
        "host": host_info(),
        "config": args.config,
        "population": args.population,
        "episode_seconds": args.seconds,
        "one_run": one,
        "batch": batch,
        "sequential_s_per_generation": sequential,
        "sequential_note": f"one run's steady time x {args.seeds} (identical programs)",
        "speedup": sequential / batch["steady_s_per_generation"],
    }
    print(json_text({k: v for k, v in result.items() if k != "host"}), flush=True)
    if args.out:
        with open(output_file(args.out), "w") as f:
            f.write(json_text(result, indent=1))
    return result


if __name__ == "__main__":
    script(main)
