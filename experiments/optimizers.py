"""The paper's GA against the OpenAI-ES and evosax's strategies on one configuration, at the same
evaluation budget (population x generations, the ES's 1 + 2k counted as it evaluates), each on the
same seeds in one batch: best fitness and speed per seed, and a plot of the best so far per
generation (median over the seeds, their range shaded).

  python experiments/optimizers.py --out runs/optimizers [--optimizers ga es evosax:CMA_ES evosax:SNES]

A folder of an earlier call with the same settings is resumed (a finished run: only read back).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import backends, evolve, settings
from mtran_jax.cli import Parser, output_file, parse_seeds, script
from mtran_jax.jsonfile import json_text
from mtran_jax.optim import es
from mtran_jax.run import folder as runfolder
from mtran_jax.run import runner


def evaluations(optimizer: str, population: int) -> int:
    """Individuals an optimizer evaluates per generation at ``population``."""
    return es.evaluated(population) if optimizer == "es" else population


def one(args, optimizer: str, seeds: list[int]) -> dict:
    folder = args.out / optimizer.replace(":", "_")
    cfg = settings.override(
        settings.defaults(),
        {
            settings.defaults().population(optimizer)[0]: args.population,
            "ga.generations": args.generations,
            "episode.seconds": args.seconds,
        },
    )
    go = {"resume": folder} if runfolder.is_run(folder) else {"out": folder, "cfg": cfg, "seeds": seeds}
    kw = {"backend": args.backend, "optimizer": optimizer} if "out" in go else {}
    r = runner.finished(evolve(args.config, **go, **kw, outputs=False))
    best = [max(h, key=lambda x: x["best"]) for h in r.history]
    return {
        "optimizer": optimizer,
        "evaluations_per_generation": evaluations(optimizer, args.population),
        "generations": [len(h) for h in r.history],
        "best_fitness": [b["best"] for b in best],
        "speed_cm_s": [100 * b["speed"] for b in best],
        "frequency_hz": [b["frequency"] for b in best],
        "median": float(np.median([b["best"] for b in best])),
        "curves": [np.maximum.accumulate([x["best"] for x in h]).tolist() for h in r.history],
    }


def plot(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for row in rows:
        n = max(len(c) for c in row["curves"])
        c = np.array([c + [c[-1]] * (n - len(c)) for c in row["curves"]])
        g = np.arange(1, n + 1)
        (line,) = ax.plot(g, np.median(c, axis=0), label=row["optimizer"])
        ax.fill_between(g, c.min(axis=0), c.max(axis=0), color=line.get_color(), alpha=0.15)
    ax.set(xlabel="generation", ylabel="best fitness so far (eq. 7)", title=title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> dict:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/optimizers"))
    ap.add_argument("--config", default="four_legged")
    ap.add_argument("--optimizers", nargs="+", default=["ga", "es", "evosax:CMA_ES", "evosax:SNES"])
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--population", type=int, default=33)
    ap.add_argument("--generations", type=int, default=30)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--backend", default="cpu", choices=backends.CHOICES)
    args = ap.parse_args(argv)
    if args.backend == "cpu":
        runner.cpu_only()
    seeds = parse_seeds(args.seeds)
    rows = [one(args, o, seeds) for o in args.optimizers]
    for r in rows:
        print(json_text({k: v for k, v in r.items() if k != "curves"}), flush=True)
    doc = {"config": args.config, "seeds": seeds, "population": args.population, "generations": args.generations}
    doc |= {"seconds": args.seconds, "backend": args.backend, "rows": rows}
    output_file(args.out / "optimizers.json").write_text(json_text(doc, indent=1))
    title = f"{args.config}: {args.population} x {args.generations} generations, {len(seeds)} seeds"
    plot(rows, args.out / "optimizers.png", title)
    return doc


if __name__ == "__main__":
    script(main)
