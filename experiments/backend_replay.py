"""Does a gait evolved on one backend walk the same on the other? Each best.json's genome is
evaluated on MuJoCo C (the cpu backend, float64) and on MJX (float32, on JAX's default device:
the GPU where there is one) under the same settings and MJCF; the table gives fitness and speed on
both and their relative difference.

  python experiments/backend_replay.py --best A/best.json [B/best.json ...] --settings calibrated --out DIR
"""

from __future__ import annotations

import json
from pathlib import Path

import jax

import mtran_jax  # noqa: F401
from mtran_jax import fidelity, settings
from mtran_jax.cli import Parser, script


def replay(morph, cfg, g, backend: str) -> dict:
    r = fidelity.evaluate(morph, cfg, g, backend)
    return {"fitness": r["fitness"][0], "speed_cm_s": 100 * r["speed"][0], "valid": r["valid"][0]}


def main(argv=None) -> dict:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--best", nargs="+", type=Path, required=True, help="best.json files")
    ap.add_argument("--settings", default=None, help="the settings file or preset the genomes evolved under")
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--out", type=Path, default=Path("experiments/results/backend_replay"))
    args = ap.parse_args(argv)
    rows = []
    for path in args.best:
        morph, best, g = fidelity.load_genomes(path)
        base = settings.load(args.settings, saved=best.get("settings"))
        cfg = settings.override(base, {"episode.seconds": args.seconds})
        cpu, mjx = replay(morph, cfg, g, "cpu"), replay(morph, cfg, g, "mjx")
        row = {
            "configuration": morph.name,
            "best": str(path),
            "recorded_fitness": best.get("fitness"),
            "cpu": cpu,
            "mjx": mjx,
            "mjx_device": jax.devices()[0].device_kind,
            "fitness_change": (mjx["fitness"] - cpu["fitness"]) / abs(cpu["fitness"]),
            "speed_change": (mjx["speed_cm_s"] - cpu["speed_cm_s"]) / abs(cpu["speed_cm_s"]),
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"settings": args.settings, "seconds": args.seconds, "rows": rows}
    (args.out / "backend_replay.json").write_text(json.dumps(doc, indent=1))
    lines = [
        "| config | recorded | MuJoCo C: fitness | cm/s | MJX: fitness | cm/s | change: fitness | speed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        c, m = r["cpu"], r["mjx"]
        rec = "-" if r["recorded_fitness"] is None else f"{r['recorded_fitness']:.1f}"
        lines.append(
            f"| {r['configuration']} | {rec} | {c['fitness']:.1f} | {c['speed_cm_s']:.1f} | {m['fitness']:.1f} | "
            f"{m['speed_cm_s']:.1f} | {100 * r['fitness_change']:+.1f}% | {100 * r['speed_change']:+.1f}% |"
        )
    (args.out / "backend_replay.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return doc


if __name__ == "__main__":
    script(main)
