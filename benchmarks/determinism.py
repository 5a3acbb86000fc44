"""Is one evaluation of a population bit-identical when repeated, in one process and across processes?

Evaluates the same random population of a configuration twice with one compiled program and
prints whether the fitness arrays are identical, the largest difference, a digest of the bytes
(compare it between processes, or between XLA flag sets such as
``--xla_gpu_deterministic_ops=true``) and the steps/s of the second evaluation.

  python benchmarks/determinism.py --config four_legged --population 150 --seconds 1.5
"""

from __future__ import annotations

import hashlib
import time

import jax
import numpy as np

import mtran_jax  # noqa: F401  (process defaults first)
from mtran_jax import settings
from mtran_jax.cli import Parser, at_least, output_file, script
from mtran_jax.cli.bench import host_info, setup
from mtran_jax.jsonfile import json_text
from mtran_jax.model import genome
from mtran_jax.sim import backend


def main(argv=None) -> dict:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="four_legged")
    ap.add_argument("--population", type=at_least(1), default=150)
    ap.add_argument("--seconds", type=float, default=1.5)
    ap.add_argument("--backend", choices=["mjx", "warp", "cpu"], default="mjx")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    cfg = settings.override(settings.defaults(), [f"episode.seconds={args.seconds}"])
    morph, mjm, ep = setup(args.config, cfg)
    pop = genome.population(jax.random.key(args.population), args.population, morph.num, cfg)
    evaluate = backend.make(args.backend, mjm, ep).evaluate
    first = np.asarray(jax.block_until_ready(evaluate(pop)).fitness)
    t0 = time.perf_counter()
    second = np.asarray(jax.block_until_ready(evaluate(pop)).fitness)
    run_s = time.perf_counter() - t0
    doc = {
        "config": args.config,
        "backend": args.backend,
        "population": args.population,
        "seconds": args.seconds,
        "host": host_info(),
        "identical_in_process": bool(np.array_equal(first, second)),
        "max_abs_difference": float(np.max(np.abs(first - second))),
        "median_rel_difference": float(np.median(np.abs(first - second) / np.maximum(np.abs(first), 1e-9))),
        "individuals_differing": int(np.sum(first != second)),
        "fitness_median": float(np.median(second)),
        "digest": hashlib.sha256(second.tobytes()).hexdigest()[:16],
        "steps_per_s": args.population * ep.n_ctrl * ep.n_sub / run_s,
    }
    print(json_text(doc), flush=True)
    if args.out:
        with open(output_file(args.out), "w") as f:
            f.write(json_text(doc | {"fitness": second.tolist()}, indent=1))
    return doc


if __name__ == "__main__":
    script(main)
