"""Motor calibration: the reduced GA on the legged configurations under several motor laws.

The paper's motor constants (Vortex's DC motor model) are not published; Table III gives 1.9 N·m
and 0.5π rad/s. Each variant below changes only ``motor.no_load_speed`` (ω0) and
``motor.stall_torque`` (Ts) of τ = Ts·u − (Ts/ω0)·ω, runs ``fig8_tables`` on the same seeds, and
the table puts frequency (Table II) and speed (Table IV) beside the paper's. The chosen variant
ships as the settings preset ``calibrated`` (``--settings calibrated``).

  python experiments/motor_calibration.py --out runs/motor_calibration
"""

from __future__ import annotations

import json
import math
from pathlib import Path

try:  # imported as experiments.motor_calibration (the tests), or run as a script beside fig8_tables.py
    from experiments import fig8_tables
except ImportError:
    import fig8_tables

from mtran_jax import backends
from mtran_jax.cli import Parser, script
from mtran_jax.jsonfile import json_text

VARIANTS = {  # name: settings changed
    "table_iii": [],  # ω0 0.5π, Ts 1.9 (the defaults)
    "w0_pi": [f"motor.no_load_speed={math.pi}"],  # the preset `calibrated`
    "w0_pi_ts_3.8": [f"motor.no_load_speed={math.pi}", "motor.stall_torque=3.8"],
    "w0_2pi": [f"motor.no_load_speed={2 * math.pi}"],
}


def main(argv=None) -> dict:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/motor_calibration"))
    ap.add_argument("--configs", nargs="+", default=["four_legged", "six_legged", "h_shaped"])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--population", type=int, default=20)
    ap.add_argument("--generations", type=int, default=15)
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--backend", default="cpu", choices=backends.CHOICES)
    ap.add_argument("--tabulate", action="store_true", help="only tabulate the variant folders already in --out")
    args = ap.parse_args(argv)
    rows = []
    for name in args.variants:
        sets = [x for s in VARIANTS[name] for x in ("--set", s)]
        if not args.tabulate:
            fig8_tables.main(
                [
                    "--out",
                    str(args.out / name),
                    "--configs",
                    *args.configs,
                    "--seeds",
                    args.seeds,
                    "--population",
                    str(args.population),
                    "--generations",
                    str(args.generations),
                    "--seconds",
                    str(args.seconds),
                    "--backend",
                    args.backend,
                    *sets,
                ]
            )
        for r in json.loads((args.out / name / "fig8_tables.json").read_text())["rows"]:
            rows.append({"variant": name, "settings": VARIANTS[name]} | r)
    lines = [
        "| variant | config | frequency (Hz) | Table II | speed (cm/s) | Table IV | best fitness |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['variant']} | {r['paper']} {r['config']} | {r['frequency_hz']:.2f} | {r['paper_frequency_hz']:.2f}"
            f" | {r['speed_cm_s']:.1f} | {r['paper_speed_cm_s']:.1f} | {r['best_fitness']:.1f} |"
        )
    (args.out / "motor_calibration.md").write_text("\n".join(lines) + "\n")
    doc = {
        "seeds": args.seeds,
        "population": args.population,
        "generations": args.generations,
        "seconds": args.seconds,
        "rows": rows,
    }
    (args.out / "motor_calibration.json").write_text(json_text(doc, indent=1))
    print("\n".join(lines))
    return doc


if __name__ == "__main__":
    script(main)
