"""Figs. 7, 9-12 and §IV-C-E for an evolved gait (default: the paper-scale run of (a)).

- Fig. 9: phase-space trajectory of the front-leg base joint (CPG 6) and all joint angles.
- Fig. 10: the evolved connections of CPGs 6 and 8, and how mirror-symmetric the network is.
- Fig. 11: the coupling signals s of CPGs 6 and 8, their phase difference, and whether the
  diagonal legs move together (a trot).
- Fig. 12: an external force applied twice to the front-right leg; the time until the rhythm
  of joint 6 recovers (phase back within 0.5 rad of the undisturbed run).
- §IV-C-E: the real-time CPG controller against playback of the recorded joint angles (a
  position servo) on every terrain: distance, speed, heading change, failures, hip amplitude.

  python experiments/gait_analysis.py --best mtran_jax/gaits/four_legged_best.json \
      --out runs/gait_a [--seconds 15]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import settings
from mtran_jax.analysis.playback import compare, setup
from mtran_jax.cli import Parser, fidelity, script
from mtran_jax.errors import MtranError
from mtran_jax.jsonfile import json_text
from mtran_jax.model import gait as analysis
from mtran_jax.robot import morphology
from mtran_jax.run import runner
from mtran_jax.sim import simulate


def plots(out: Path, morph, traj, dt, pert, base):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6), dpi=90)
    half = slice(len(traj.time) // 2, None)
    ax[0].plot(np.degrees(traj.angles[half, 6]), np.degrees(traj.velocity[half, 6]), lw=0.7)
    ax[0].set(xlabel="angle of CPG 6 (deg)", ylabel="angular velocity (deg/s)", title="Fig. 9(a) phase space")
    for j in range(traj.angles.shape[1]):
        ax[1].plot(traj.time, np.degrees(traj.angles[:, j]), lw=0.5)
    ax[1].set(
        xlabel="time (s)", ylabel="joint angles (deg)", title="Fig. 9(b)", xlim=(traj.time[-1] - 4, traj.time[-1])
    )
    ax[2].plot(traj.time, traj.coupling[:, 6], label="s of CPG 6")
    ax[2].plot(traj.time, traj.coupling[:, 8], label="s of CPG 8")
    ax[2].set(xlabel="time (s)", title="Fig. 11 feedback signals", xlim=(traj.time[-1] - 4, traj.time[-1]))
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "fig9_fig11.png")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 3), dpi=90)
    ax.plot(base.time, np.degrees(base.angles[:, 6]), color="0.7", label="undisturbed")
    ax.plot(pert.time, np.degrees(pert.angles[:, 6]), lw=1.5, label="joint 6, disturbed")
    ax.plot(pert.time, 60 * pert.output[:, 6], lw=0.7, label="CPG 6 output x 60")
    ax.set(xlabel="time (s)", ylabel="deg", title="Fig. 12: two pushes on the front-right leg")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "fig12_disturbance.png")
    plt.close(fig)


def network(morph, g) -> dict:
    w = np.asarray(g.weights, int)
    links = {c: [(j, int(w[c, j])) for j in range(morph.num) if w[c, j]] for c in (6, 8)}
    sigma = np.arange(morph.num)
    for i, j in morph.mirror:
        sigma[i], sigma[j] = j, i
    nz = [(i, j) for i in range(morph.num) for j in range(morph.num) if i != j]
    same = np.mean([w[i, j] == w[sigma[i], sigma[j]] for i, j in nz]) if morph.mirror else float("nan")
    return {"into_6": links[6], "into_8": links[8], "mirror_symmetric_fraction": float(same)}


def main(argv=None):
    runner.cpu_only()  # MuJoCo C only: this process keeps JAX off any GPU
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--best", type=Path, default=Path("mtran_jax/gaits/four_legged_best.json"))
    ap.add_argument("--out", type=Path, default=Path("runs/gait_a"))
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--push", type=float, default=30.0, help="N, lateral, 0.2 s, at 1/3 and 2/3 of the episode")
    ap.add_argument("--settings", default=None, help="settings file or preset (default: those in --best, if any)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a setting on top (repeatable)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    _, best, g = fidelity.load_best(args.best)
    robot = morphology.load(best["configuration"])
    if morphology.layout(robot) != morphology.layout("four_legged"):  # its figures read CPGs 6, 8 and its legs
        raise MtranError(
            f"--best {args.best}: a gait of {robot.name}; these figures are of configuration (a), four_legged"
        )
    # a run's best.json carries its settings; --set on top
    tree = settings.override(settings.load(args.settings, best.get("settings")), args.set)
    morph, mjm, ep = setup(best["configuration"], args.seconds, base=tree)
    dt = ep.control_dt
    m, base = simulate.run(mjm, ep, g)
    half = slice(len(base.time) // 2, None)
    names = morph.joint_names()
    base_joints = [names.index(f"{morph.modules[i].name}_j{j}") for i, j in ((4, 0), (3, 0), (8, 1), (7, 1))]
    lf, rf, lr, rr = (base.angles[half, k] for k in base_joints)
    result = {
        "frequency_hz": analysis.frequency(base.angles[half, 6], dt),
        "speed_cm_s": analysis.speed_cm_s(base.com, ep.seconds),
        "network": network(morph, g),
        "s6_s8_phase_rad": analysis.phase_difference(base.coupling[half, 6], base.coupling[half, 8], dt),
        "legs_phase_rad": {
            "front_left_vs_front_right": analysis.phase_difference(lf, rf, dt),
            "front_left_vs_rear_right": analysis.phase_difference(lf, rr, dt),
            "front_left_vs_rear_left": analysis.phase_difference(lf, lr, dt),
        },
    }
    leg = mjm.body(f"{morph.modules[3].name}_passive").id  # the front-right foot
    t1, t2 = ep.seconds / 3, 2 * ep.seconds / 3

    def push(t, d):
        d.xfrc_applied[:] = 0
        if t1 <= t < t1 + 0.2 or t2 <= t < t2 + 0.2:
            d.xfrc_applied[leg, 1] = args.push

    _, pert = simulate.run(mjm, ep, g, push=push)
    ph, ph0 = analysis.instantaneous_phase(pert.angles[:, 6]), analysis.instantaneous_phase(base.angles[:, 6])
    err = np.abs(np.angle(np.exp(1j * (ph - ph0))))  # phase lost or gained against the undisturbed run
    win = (pert.time >= t2) & (pert.time < t2 + 3.0)
    peak = int(np.flatnonzero(win)[np.argmax(err[win])])
    back = np.flatnonzero((np.arange(len(err)) > peak) & (err < 0.2))
    result["disturbance"] = {
        "force_N": args.push,
        "at_s": [t1, t2],
        "peak_phase_error_rad": float(err[peak]),
        "recovered_after_s": float(pert.time[back[0]] - pert.time[peak]) if len(back) else None,
        "final_phase_offset_rad": float(err[-1]),
    }
    plots(args.out, morph, base, dt, pert, base)
    result["terrains"] = compare(best["configuration"], g, tree, args.seconds, base.angles, joint=6)
    (args.out / "gait_analysis.json").write_text(json_text(result, indent=1))
    print(json_text({k: v for k, v in result.items() if k != "terrains"}, indent=1))


if __name__ == "__main__":
    script(main)
