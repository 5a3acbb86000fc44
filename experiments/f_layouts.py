"""Fig. 6(f) from the paper's text: which four-legged layouts fit "another type of four-legged
configuration" (1.21 Hz, 6.7 cm/s in simulation, 6.0 cm/s in hardware by playback)?

The paper's text says no more of (f) (its figure is lost): not its module count, not its legs. Each
layout below is a guess with four legs; each is evolved the same way (``--seeds`` in one batch) and its
best gait compared with Tables II and IV. The layouts:

- ``spider_fore_aft`` (the shipped ``four_legged_b``): a centre module, a one-module leg hanging from
  each axis-normal side face of its blocks, axes parallel to the centre's: the legs swing fore and aft.
- ``spider_sideways``: the same centre, each leg a module joined end-on to a side face and bent down 90°
  at its inner joint (the sign that puts every foot lowest), axis along the body: the legs swing
  sideways and lift.

  python experiments/f_layouts.py --out runs/f_layouts --settings calibrated --seeds 0-2 \
      --population 30 --generations 20 --seconds 8 --backend cpu
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import backends, evolve, settings
from mtran_jax.cli import Parser, parse_seeds, script, settings_help
from mtran_jax.jsonfile import json_text
from mtran_jax.robot import morphology
from mtran_jax.run import runner

PAPER = {"frequency_hz": 1.21, "speed_cm_s": 6.7}


def _mod(name, active, passive, axis, posture=(0, 0)):
    return {"name": name, "active": list(active), "passive": list(passive), "axis": axis, "posture": list(posture)}


def layouts() -> dict[str, dict]:
    fore_aft = morphology.read("four_legged_b")
    sideways = {
        "name": "f_spider_sideways",
        "description": "(f) guess: a centre module, four legs joined end-on to its side faces, bent down 90 deg",
        "modules": [
            _mod("C", (0, 0, 0), (1, 0, 0), "y"),
            _mod("L0", (0, 2, 0), (0, 1, 0), "x", (0, 90)),  # its passive block joins C's active block
            _mod("L1", (0, -2, 0), (0, -1, 0), "x", (0, -90)),
            _mod("L2", (1, 1, 0), (1, 2, 0), "x", (90, 0)),  # its active block joins C's passive block
            _mod("L3", (1, -1, 0), (1, -2, 0), "x", (-90, 0)),
        ],
        # only the legs' joins: the inner blocks of neighbouring legs touch side by side, unconnected
        "connections": [
            {"active": "C", "passive": "L0"},
            {"active": "C", "passive": "L1"},
            {"active": "L2", "passive": "C"},
            {"active": "L3", "passive": "C"},
        ],
    }
    return {"spider_fore_aft": fore_aft, "spider_sideways": sideways}


def main(argv=None):
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/f_layouts"))
    ap.add_argument("--layouts", nargs="+", default=list(layouts()), choices=list(layouts()))
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--population", type=int, default=30)
    ap.add_argument("--generations", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--backend", default="auto", choices=backends.CHOICES)
    ap.add_argument("--settings", default=None, help=settings_help())
    args = ap.parse_args(argv)
    if args.backend == "cpu":
        runner.cpu_only()
    seeds = parse_seeds(args.seeds)
    pairs = [
        f"ga.population={args.population}",
        f"ga.generations={args.generations}",
        f"episode.seconds={args.seconds}",
    ]
    cfg = settings.override(settings.load(args.settings), pairs)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in args.layouts:
        data = layouts()[name]
        path = args.out / f"{name}.json"
        path.write_text(json_text(morphology.read(data) if isinstance(data, str) else data, indent=1))
        morph = morphology.load(str(path))
        r = runner.finished(
            evolve(str(path), args.out / name, cfg, seeds=seeds, backend=backends.pick(args.backend), force=True)
        )
        bests = [max(h, key=lambda x: x["best"]) for h in r.history]
        i = int(np.argmax([b["best"] for b in bests]))
        rows.append(
            {
                "layout": name,
                "modules": len(morph.modules),
                "best_fitness": bests[i]["best"],
                "speed_cm_s": [round(100 * b["speed"], 2) for b in bests],
                "frequency_hz": [round(b["frequency"], 3) for b in bests],
                "best_speed_cm_s": 100 * bests[i]["speed"],
                "best_frequency_hz": bests[i]["frequency"],
            }
        )
        print(json_text(rows[-1]), flush=True)
    doc = {"paper": PAPER, "settings_preset": args.settings, "settings": pairs, "seeds": seeds, "rows": rows}
    (args.out / "f_layouts.json").write_text(json_text(doc, indent=1))
    lines = ["| layout | modules | best fitness | seeds' best gaits: cm/s | Hz | best: cm/s (paper 6.7) | Hz (1.21) |"]
    lines.append("|---|---|---|---|---|---|---|")
    for r in rows:
        cms, hz = r["speed_cm_s"], r["frequency_hz"]
        lines.append(
            f"| {r['layout']} | {r['modules']} | {r['best_fitness']:.1f} | {min(cms)}-{max(cms)} | {min(hz)}-{max(hz)} "
            f"| {r['best_speed_cm_s']:.1f} | {r['best_frequency_hz']:.2f} |"
        )
    (args.out / "f_layouts.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    script(main)
