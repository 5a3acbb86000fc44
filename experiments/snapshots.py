"""Snapshots of evolved gaits (the paper's figures of (a) walking and (b) wave-like motion).

For each best genome: one 15 s episode on MuJoCo C, a strip of frames over one oscillation cycle
from the middle of the episode, and what distinguishes the gaits in numbers: how many blocks touch
the floor on average, the COM height range, and the mean phase lag between neighbouring joints'
angles along the CPG order.

  python experiments/snapshots.py --best mtran_jax/gaits/four_legged_calibrated_best.json \
      mtran_jax/gaits/h_shaped_calibrated_best.json --settings calibrated \
      --out runs/snapshots
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import settings
from mtran_jax.cli import Parser, at_least, fidelity, script
from mtran_jax.errors import MtranError
from mtran_jax.jsonfile import json_text
from mtran_jax.model import episode, gait
from mtran_jax.robot import mjcf
from mtran_jax.run import runner
from mtran_jax.sim import simulate


def floor_contacts(mjm, qpos: np.ndarray) -> np.ndarray:
    """Per state: the number of distinct bodies touching the ground geom."""
    import mujoco  # after mtran_jax, which picks the headless GL

    d = mujoco.MjData(mjm)
    ground = {i for i in range(mjm.ngeom) if mjm.geom_bodyid[i] == 0}
    out = np.zeros(len(qpos), int)
    for t, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_forward(mjm, d)
        touching = set()
        for c in d.contact[: d.ncon]:
            if c.geom1 in ground:
                touching.add(mjm.geom_bodyid[c.geom2])
            elif c.geom2 in ground:
                touching.add(mjm.geom_bodyid[c.geom1])
        out[t] = len(touching)
    return out


def describe(best: Path, path: str | None, seconds: float, frames: int, out: Path) -> dict:
    morph, doc, g = fidelity.load_best(best)
    base = settings.load(path, doc.get("settings"))  # a run's best.json carries its settings; fig8_tables' does not
    cfg = settings.override(base, {"episode.seconds": seconds})
    mjm = mjcf.build_model(morph, cfg)
    ep = episode.make_episode(mjm, morph, cfg)
    metrics, traj = simulate.run(mjm, ep, g)
    dt = ep.control_dt
    half = slice(len(traj.time) // 2, None)
    hz = float(np.asarray(metrics.frequency))  # as in the fitness metrics and Table II
    start = len(traj.time) // 2
    cycle = int(round(1.0 / hz / dt)) if hz > 0 else len(traj.time) // 4
    picks = start + np.linspace(0, cycle, frames, endpoint=False).astype(int)
    contacts = floor_contacts(mjm, traj.qpos[half])
    lags = [
        abs(gait.phase_difference(traj.angles[half, i], traj.angles[half, i + 1], dt)) for i in range(morph.num - 1)
    ]
    row = {
        "configuration": morph.name,
        "best": str(best),
        "fitness": float(np.asarray(metrics.fitness)),
        "speed_cm_s": gait.speed_cm_s(traj.com, ep.seconds),
        "frequency_hz": hz,
        "bodies": mjm.nbody - 1,  # blocks and links
        "mean_bodies_on_floor": float(contacts.mean()),
        "com_height_range_cm": float(100 * np.ptp(traj.com[half][:, 2])),
        "mean_neighbour_phase_lag_rad": float(np.nanmean(lags)),
        "frame_times_s": [float(traj.time[i]) for i in picks],
    }
    try:
        from PIL import Image

        from mtran_jax.analysis import render

        imgs = render.frames(mjm, traj.qpos[picks], 240, 180)
        Image.fromarray(np.concatenate(imgs, axis=1)).save(out / f"snapshots_{morph.name}.png")
        row["picture"] = f"snapshots_{morph.name}.png"
    except MtranError as e:  # no offscreen GL: the numbers still stand
        row["picture"] = f"not rendered: {e}"
    return row


def main(argv=None) -> dict:
    runner.cpu_only()  # MuJoCo C only: this process keeps JAX off any GPU
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--best", nargs="+", type=Path, required=True, help="best.json files (fig8_tables writes them)")
    ap.add_argument("--settings", default=None, help="the settings file or preset the genomes evolved under")
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--frames", type=at_least(1), default=6)
    ap.add_argument("--out", type=Path, default=Path("runs/snapshots"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = [describe(b, args.settings, args.seconds, args.frames, args.out) for b in args.best]
    doc = {"settings": args.settings, "seconds": args.seconds, "rows": rows}
    (args.out / "snapshots.json").write_text(json_text(doc, indent=1))
    for r in rows:
        print(json_text(r))
    return doc


if __name__ == "__main__":
    script(main)
