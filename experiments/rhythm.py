"""§IV-E's question of the paper's wheel: does the gait's rhythm hold where the ground changes?

Each gait (a ``best.json``, or a ``transfer.json`` row written out as one) runs with its CPG on flat ground
and on the terrains given (MuJoCo C, its own settings); per window of ``--window`` seconds: the amplitude
(peak to peak) and frequency of the joint that swings most on flat ground, and the distance its COM went
(``travel_m``; ``distance_m`` is the whole episode's).
Its verdict per terrain: the amplitude's median over the windows as a share of flat ground's (the paper's
wheel rolled down its slope "with a fixed shape": a share near 0). A plot of the three over time.

The slopes rise along +x (``slope_up``) or fall along it (``slope_down``), whichever way a gait goes;
``downhill`` and ``uphill`` are the slope that falls or rises along the gait's own travel on flat ground
(its COM's x displacement: a gait going -x goes downhill on ``slope_up``), so the paper's test "down the
slope" is the same test for every gait; ``travel_x_m`` says how much of a gait's travel lies along x.

  python experiments/rhythm.py --best RUN_A/best.json RUN_B/best.json --labels plain sensory \\
      --terrains downhill uneven --out runs/rhythm
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import settings
from mtran_jax.analysis.playback import setup, widest_joint
from mtran_jax.cli import Parser, fidelity, script
from mtran_jax.jsonfile import json_text
from mtran_jax.model import gait
from mtran_jax.run import runner
from mtran_jax.sim import simulate


def windows(traj, joint: int, dt: float, window: float) -> dict:
    """Per window of the episode: the joint's amplitude (degrees) and frequency (Hz), the COM's travel (m)."""
    n = max(2, int(round(window / dt)))
    rows = {"t_s": [], "amplitude_deg": [], "frequency_hz": [], "travel_m": []}
    for a in range(0, len(traj.angles) - n + 1, n):
        x = traj.angles[a : a + n, joint]
        rows["t_s"].append(float((a + n) * dt))
        rows["amplitude_deg"].append(float(np.degrees(np.ptp(x))))
        rows["frequency_hz"].append(gait.frequency(x, dt))
        rows["travel_m"].append(float(np.linalg.norm(traj.com[a + n, :2] - traj.com[a, :2])))
    return rows


HEADED = {"downhill": ("slope_down", "slope_up"), "uphill": ("slope_up", "slope_down")}  # (going +x, going -x)


def ground(terrain: str, travel_x: float) -> str:
    """The terrain a gait that went ``travel_x`` metres along x on flat ground runs for ``terrain``."""
    return HEADED[terrain][travel_x < 0] if terrain in HEADED else terrain


def judge(path: Path, terrains: list[str], seconds: float, window: float) -> dict:
    _, best, g = fidelity.load_best(path)
    base = settings.load(saved=best.get("settings"), source=str(path))
    out = {"best": str(path), "terrains": {}}
    joint = travel_x = None
    for terrain in ["normal", *terrains]:
        physical = ground(terrain, travel_x or 0.0)  # flat ground comes first: travel_x is its heading
        morph, mjm, ep = setup(best["configuration"], seconds, physical, base)
        m, traj = simulate.run(mjm, ep, g)
        joint = widest_joint(traj.angles) if joint is None else joint  # flat ground's widest joint throughout
        w = windows(traj, joint, ep.control_dt, window)
        out["joint"] = morph.joint_names()[joint]
        travel = traj.com[-1, :2] - traj.com[0, :2]
        travel_x = float(travel[0]) if travel_x is None else travel_x  # flat ground's heading
        out["terrains"][terrain] = w | {
            "ground": physical,
            "fitness": float(m.fitness),
            "valid": bool(m.valid),
            "distance_m": float(np.linalg.norm(travel)),
            "travel_x_m": float(travel[0]),
        }
    flat = np.median(out["terrains"]["normal"]["amplitude_deg"])
    for w in out["terrains"].values():
        w["amplitude_share"] = float(np.median(w["amplitude_deg"]) / flat) if flat > 0 else None
    return out


def plot(path: Path, gaits: list[dict], labels: list[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    terrains = list(gaits[0]["terrains"])
    fig, axes = plt.subplots(
        3, len(terrains), figsize=(3.2 * len(terrains), 7), dpi=100, sharex=True, sharey="row", squeeze=False
    )
    for g, label in zip(gaits, labels, strict=True):
        for c, terrain in enumerate(terrains):
            w = g["terrains"][terrain]
            for r, key in enumerate(("amplitude_deg", "frequency_hz", "travel_m")):
                axes[r, c].plot(w["t_s"], w[key], marker="o", label=label)
            axes[0, c].set_title(terrain)
    axes[0, 0].set_ylabel("amplitude (°)")
    axes[1, 0].set_ylabel("frequency (Hz)")
    axes[2, 0].set_ylabel("COM travel per window (m)")
    for ax in axes[2]:
        ax.set_xlabel("time (s)")
    axes[0, -1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None) -> dict:
    runner.cpu_only()  # MuJoCo C only
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--best", type=Path, nargs="+", required=True, help="best.json of each gait")
    ap.add_argument("--labels", nargs="+", help="a name per gait for the plot (default: its file)")
    terrains = [*settings.CHOICES["physics.terrain"], *HEADED]
    ap.add_argument("--terrains", nargs="+", default=["downhill", "uneven"], choices=terrains)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--window", type=float, default=3.0, help="seconds per window")
    ap.add_argument("--out", type=Path, default=Path("runs/rhythm"))
    args = ap.parse_args(argv)
    labels = args.labels or [str(p) for p in args.best]
    if len(labels) != len(args.best):
        ap.error(f"--labels: {len(labels)} names for {len(args.best)} gaits")
    args.out.mkdir(parents=True, exist_ok=True)
    gaits = [
        judge(p, args.terrains, args.seconds, args.window) | {"label": lab}
        for p, lab in zip(args.best, labels, strict=True)
    ]
    doc = {"seconds": args.seconds, "window_s": args.window, "gaits": gaits}
    (args.out / "rhythm.json").write_text(json_text(doc, indent=1))
    plot(args.out / "rhythm.png", gaits, labels)
    for g in gaits:
        shares = ", ".join(
            f"{t} ({w['ground']}) {100 * w['amplitude_share']:.0f}%, {w['distance_m']:.2f} m"
            for t, w in g["terrains"].items()
        )
        print(f"{g['label']}: joint {g['joint']}: amplitude against flat ground, distance: {shares}")
    return doc


if __name__ == "__main__":
    script(main)
