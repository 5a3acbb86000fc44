"""§IV-C-E: the real-time CPG controller against playback of its recorded joint angles, on every terrain.

For each evolved gait (a ``best.json``): the CPG runs on normal ground and its joint angles, one sample
per 15 ms control step, become the playback sequence (a position servo through the same motors); then
both controllers run on normal, sticky, slippery, uneven ground and up and down a slope. Per terrain
and controller: distance, speed, height climbed, heading change, failure (invalid, or ended on its
side) and the amplitude of the gait's widest joint (does the CPG change its step where the ground changes? Fig. 18).

  python experiments/terrains.py --best RUN/wheel/best.json RUN/thread/best.json --settings calibrated \
      --out experiments/results/terrains [--seconds 15]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import analysis, episode, fidelity, mjcf, morphology, runner, settings, simulate
from mtran_jax.cli import Parser, script

TERRAINS = ["normal", "sticky", "slippery", "uneven", "slope_up", "slope_down"]


def setup(config, seconds, terrain="normal", base=None):
    cfg = settings.override(base or settings.load(), {"episode.seconds": seconds, "physics.terrain": terrain})
    morph = morphology.load(config)
    mjm = mjcf.build_model(morph, cfg)
    return morph, mjm, episode.make_episode(mjm, morph, cfg)


def fell_over(qpos: np.ndarray, com: np.ndarray) -> bool:
    """Ended on its side: the root block's axis that started across the direction of travel tilts more
    than 60 degrees from the horizontal. Turning about that axis is no fall (a wheel rolls about it, a
    thread arches about it), nor is turning about the vertical (a change of heading)."""
    import mujoco

    def axes(q):
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q[3:7])
        return m.reshape(3, 3)  # columns: the block's axes in the world

    travel = com[-1, :2] - com[0, :2]
    travel = travel / np.linalg.norm(travel) if np.linalg.norm(travel) > 1e-3 else np.array([1.0, 0.0])
    across = np.array([-travel[1], travel[0], 0.0])
    k = int(np.argmax(np.abs(axes(qpos[0]).T @ across)))
    return bool(abs(axes(qpos[-1])[2, k]) > np.sin(np.radians(60)))


def heading_change(com: np.ndarray) -> float:
    """Degrees between the direction of the first and the last third of the COM path."""
    n = len(com) // 3
    a, b = com[n, :2] - com[0, :2], com[-1, :2] - com[-n, :2]
    if min(np.linalg.norm(a), np.linalg.norm(b)) < 1e-3:
        return float("nan")
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def compare(config, g, tree, seconds, recorded, joint) -> list[dict]:
    """CPG against playback of ``recorded`` (joint angles per control step) on every terrain."""
    rows = []
    for terrain in TERRAINS:
        _, mjm, ep = setup(config, seconds, terrain, tree)
        for mode in ("cpg", "playback"):
            m, tr = simulate.run(mjm, ep, g) if mode == "cpg" else simulate.run(mjm, ep, playback=recorded)
            rows.append(
                {
                    "terrain": terrain,
                    "controller": mode,
                    "distance_m": float(np.linalg.norm(tr.com[-1, :2] - tr.com[0, :2])),
                    "speed_cm_s": analysis.speed_cm_s(tr.com, ep.seconds),
                    "heading_change_deg": heading_change(tr.com),
                    "climb_m": float(tr.com[-1, 2] - tr.com[0, 2]),  # up or down the slope (+x rises)
                    "failure": "invalid" if not m.valid else "on its side" if fell_over(tr.qpos, tr.com) else None,
                    "amplitude_deg": float(np.degrees(np.ptp(tr.angles[len(tr.time) // 2 :, joint]))),
                }
            )
            print(json.dumps(rows[-1]), flush=True)
    return rows


def widest_joint(angles: np.ndarray) -> int:
    """The joint that swings most in the second half of a run."""
    return int(np.argmax(np.ptp(angles[len(angles) // 2 :], axis=0)))


def table(name: str, joint: str, rows: list[dict]) -> list[str]:
    lines = [
        f"{name} (amplitude: joint {joint})",
        "",
        "| terrain | CPG: m | climb (m) | heading (°) | amplitude (°) | playback: m | climb (m) | heading (°) "
        "| amplitude (°) | failures |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cpg, play in zip(rows[::2], rows[1::2], strict=True):
        failed = [f"{c}: {r['failure']}" for c, r in (("CPG", cpg), ("playback", play)) if r["failure"]]
        cells = [
            f"{r['distance_m']:.3f} | {r['climb_m']:+.3f} | {r['heading_change_deg']:.1f} | {r['amplitude_deg']:.1f}"
            for r in (cpg, play)
        ]
        lines.append(f"| {cpg['terrain']} | {cells[0]} | {cells[1]} | {', '.join(failed) or 'none'} |")
    return lines + [""]


def main(argv=None):
    runner.cpu_only()  # MuJoCo C only: this process keeps JAX off any GPU
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--best", type=Path, nargs="+", required=True, help="best.json of each gait")
    ap.add_argument("--out", type=Path, default=Path("experiments/results/terrains"))
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--settings", default=None, help="settings file or preset (default: those in --best, if any)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a setting on top (repeatable)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    doc, lines = {"seconds": args.seconds, "settings_preset": args.settings, "gaits": []}, []
    for path in args.best:
        _, best, g = fidelity.load_best(path)
        tree = settings.override(settings.load(args.settings, best.get("settings")), args.set)
        morph, mjm, ep = setup(best["configuration"], args.seconds, base=tree)
        _, recorded = simulate.run(mjm, ep, g)
        joint = widest_joint(recorded.angles)
        rows = compare(best["configuration"], g, tree, args.seconds, recorded.angles, joint)
        name = morph.joint_names()[joint]
        doc["gaits"].append({"best": str(path), "configuration": best["configuration"], "joint": name, "rows": rows})
        lines += table(best["configuration"], name, rows)
    (args.out / "terrains.json").write_text(json.dumps(doc, indent=1))
    (args.out / "terrains.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    script(main)
