"""How robust evolved gaits are: each best.json judged in fresh perturbed worlds and by the chaos
probe (``mtran_jax/analysis/robustness.py``) on MuJoCo C, under the settings of its own run; a table of the
records and, with ``--write``, each record stored in its best.json (as a run's report stores it).

  python experiments/robustness.py mtran_jax/gaits/*_best.json --out docs/results/robustness_gaits.json [--write]
"""

from __future__ import annotations

import jax
import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import settings
from mtran_jax.analysis import robustness
from mtran_jax.cli import Parser, output_file, script
from mtran_jax.jsonfile import json_text, read_json
from mtran_jax.model import episode, genome
from mtran_jax.robot import mjcf, morphology
from mtran_jax.run import runner
from mtran_jax.sim.cpu import CpuBackend


def judge(path: str) -> dict:
    doc = read_json(path)
    cfg = settings.load(saved=doc.get("settings"), source=path)
    own = doc["configuration"]  # a best.json of an earlier version names its preset
    morph = morphology.load(own) if isinstance(own, str) else morphology.parse(own, path)
    mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
    ep = episode.make_episode(mjm, morph, cfg)
    g = genome.from_json(doc["genome"], morph.num)
    sim = CpuBackend(mjm, ep)
    try:
        batch = jax.tree.map(lambda x: np.asarray(x)[None], g)
        rec = robustness.judge(sim, batch, [int(doc.get("seed", 0))], cfg, mjm, ep)[0]
    finally:
        sim.close()
    return {"gait": path, "configuration": morph.name, "recorded_fitness": doc.get("fitness"), **rec}


def main(argv=None) -> list[dict]:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("best", nargs="+", help="best.json files")
    ap.add_argument("--out", default=None, help="the table as JSON")
    ap.add_argument("--write", action="store_true", help="store each record in its best.json")
    args = ap.parse_args(argv)
    runner.cpu_only()
    rows = []
    for path in args.best:
        rows.append(judge(path))
        r = rows[-1]
        cells = [r["configuration"], path, f"{r['nominal']:.1f}", f"{r['median']:.1f}", f"{r['q10']:.1f}"]
        cells += [f"{r['q90']:.1f}", _pct(r["share"]), str(r["failed"]), _pct(r["chaos"]["spread"])]
        print(f"| {' | '.join(cells)} |", flush=True)
        if args.write:
            text = output_file(path).read_text()
            doc = read_json(path)
            doc["robustness"] = {k: v for k, v in r.items() if k not in ("gait", "configuration", "recorded_fitness")}
            output_file(path).write_text(json_text(doc, indent=1 if "\n" in text.strip() else None))  # its own layout
    if args.out:
        output_file(args.out).write_text(json_text({"rows": rows}, indent=1))
    return rows


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.0f}%"


if __name__ == "__main__":
    script(main)
