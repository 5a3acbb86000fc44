"""§IV-C-E: an evolved gait's real-time CPG controller against playback of its own recorded joint
angles (a position servo through the same motors), on every terrain.

``compare`` runs both controllers on normal, sticky, slippery, uneven ground and up and down a slope;
per terrain and controller: distance, speed, height climbed, heading change, failure (invalid, or
ended on its side) and the amplitude of one joint (does the CPG change its step where the ground
changes? Fig. 18).
"""

from __future__ import annotations

import numpy as np

from .. import settings
from ..jsonfile import json_text
from ..model import episode
from ..model import gait as analysis
from ..robot import mjcf, morphology
from ..sim import simulate

TERRAINS = ["normal", "sticky", "slippery", "uneven", "slope_up", "slope_down"]


def setup(config, seconds, terrain="normal", base=None):
    cfg = settings.override(base or settings.load(), {"episode.seconds": seconds, "physics.terrain": terrain})
    morph = morphology.load(config)
    mjm = mjcf.build_model(morph, cfg)
    return morph, mjm, episode.make_episode(mjm, morph, cfg)


def fell_over(qpos: np.ndarray, com: np.ndarray, travel: np.ndarray | None = None) -> bool:
    """Ended on its side: the root block's axis that started across the direction of travel (the COM's,
    or ``travel``, (2,): that of another episode of the same start) tilts more than 60 degrees from the
    horizontal. Turning about that axis is no fall (a wheel rolls about it, a thread arches about it),
    nor is turning about the vertical (a change of heading)."""
    import mujoco

    def axes(q):
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q[3:7])
        return m.reshape(3, 3)  # columns: the block's axes in the world

    travel = com[-1, :2] - com[0, :2] if travel is None else np.asarray(travel, float)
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
            print(json_text(rows[-1]), flush=True)
    return rows


def widest_joint(angles: np.ndarray) -> int:
    """The joint that swings most in the second half of a run."""
    return int(np.argmax(np.ptp(angles[len(angles) // 2 :], axis=0)))
