"""§IV-D/E for the wheel (d): the largest connection force under real-time CPG control and under
playback of the recorded joint angles, against the 83 N magnet force (Table III), on normal ground
and slopes.

  python experiments/connection_force.py --best mtran_jax/gaits/wheel_calibrated_best.json \
      --out runs/wheel_force [--seconds 15]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import settings
from mtran_jax.cli import Parser, fidelity, script, settings_help
from mtran_jax.jsonfile import json_text
from mtran_jax.model import episode, gait
from mtran_jax.robot import mjcf
from mtran_jax.run import runner
from mtran_jax.sim import simulate

MAGNET_N = 83.0  # Table III connecting force


def main(argv=None):
    runner.cpu_only()  # MuJoCo C only: this process keeps JAX off any GPU
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--best", type=Path, required=True, help="a best.json (configuration and genome)")
    ap.add_argument("--out", type=Path, default=Path("runs/wheel_force"))
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--terrains", nargs="+", default=["normal", "slope_up", "slope_down"])
    ap.add_argument("--settings", default=None, help=settings_help())
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    morph, best, g = fidelity.load_best(args.best)
    rows, recorded = [], None
    for terrain in args.terrains:
        cfg = settings.override(
            settings.load(args.settings), {"episode.seconds": args.seconds, "physics.terrain": terrain}
        )
        mjm = mjcf.build_model(morph, cfg)
        ep = episode.make_episode(mjm, morph, cfg)
        _, cpg_run = simulate.run(mjm, ep, g)
        if recorded is None:  # the playback sequence is recorded on the first (normal) ground
            recorded = cpg_run.angles
        _, play = simulate.run(mjm, ep, playback=recorded)
        for mode, tr in (("cpg", cpg_run), ("playback", play)):
            f = tr.connection_force[5:]  # after the first 75 ms of settling
            rows.append(
                {
                    "terrain": terrain,
                    "controller": mode,
                    "max_connection_force_N": float(f.max()),
                    "p99_connection_force_N": float(np.percentile(f, 99)),
                    "over_83N_fraction": float(np.mean(f > MAGNET_N)),
                    "speed_cm_s": gait.speed_cm_s(tr.com, ep.seconds),
                    "climb_m": float(tr.com[-1, 2] - tr.com[0, 2]),  # up (+) or down the slope
                }
            )
            print(json_text(rows[-1]), flush=True)
    (args.out / "connection_force.json").write_text(json_text({"best": str(args.best), "rows": rows}, indent=1))
    lines = [
        "| terrain | controller | max connection force (N) | 99th percentile (N) | time over 83 N | speed (cm/s) "
        "| climb (m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['terrain']} | {r['controller']} | {r['max_connection_force_N']:.1f} | "
            f"{r['p99_connection_force_N']:.1f} | {100 * r['over_83N_fraction']:.1f}% | {r['speed_cm_s']:.1f} | "
            f"{r['climb_m']:+.3f} |"
        )
    (args.out / "connection_force.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    script(main)
