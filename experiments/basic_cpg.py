"""The paper's Fig. 5 and §III-C: basic CPG behaviour with the physics.

Stand-alone CPG (one CPG driving one joint of `single`, no connections), Case I (the two
CPGs of `single`, weight +1 both ways), Case II (-1), Case III on `two_module` (CPGs
0 -> 1 -> 2 -> 0 with weight -1, CPG 3 uncoupled: caterpillar motion). Writes a figure like
Fig. 5 and a JSON/markdown table of frequency and phase difference beside the paper's.

  python experiments/basic_cpg.py --out runs/basic_cpg [--seconds 20]
"""

from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp

import mtran_jax  # noqa: F401
from mtran_jax import settings
from mtran_jax.analysis import identify
from mtran_jax.cli import Parser, script, seed
from mtran_jax.jsonfile import json_text
from mtran_jax.model import episode, gait
from mtran_jax.model.genome import Genome
from mtran_jax.robot import mjcf, morphology
from mtran_jax.run import runner
from mtran_jax.sim import simulate

PAPER = identify.PAPER


def run(seconds: float, seed: int, set_=()):
    cfg = settings.override(settings.defaults(), [f"episode.seconds={seconds}", *set_])
    rows, trajs = [], {}
    for case in identify.cases():
        label, config, W, used = case
        morph = morphology.load(config)
        mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
        ep = episode.make_episode(mjm, morph, cfg)
        x0 = identify.initial_states(case, morph.num, seed)
        genome = Genome(jnp.asarray(W, jnp.int8), jnp.asarray(x0, jnp.float32))
        metrics, traj = simulate.run(mjm, ep, genome)
        freq, phases = identify.rhythm(traj.output, used, ep.control_dt)
        rows.append(
            {
                "case": label,
                "config": config,
                "frequency_hz": freq,
                "paper_frequency_hz": PAPER[label][0],
                "phase_rad": phases,
                "paper_phase_rad": PAPER[label][1],
                "speed_cm_s": gait.speed_cm_s(traj.com, ep.seconds),
            }
        )
        trajs[label] = (traj, used)
    return rows, trajs


def figure(path, trajs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(trajs), 1, figsize=(7, 7), dpi=90, sharex=True)
    for ax, (label, (traj, used)) in zip(axes, trajs.items(), strict=True):
        for j in used:
            ax.plot(traj.time, traj.output[:, j], lw=0.9, label=f"CPG {j}")
        ax.set_title(label, fontsize=9)
        ax.set_ylabel("output")
        ax.set_xlim(traj.time[-1] - 5, traj.time[-1])
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None):
    runner.cpu_only()  # MuJoCo C only: this process keeps JAX off any GPU
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/basic_cpg")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--seed", type=seed, default=0)
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, trajs = run(args.seconds, args.seed, args.set)
    figure(out / "fig5_basic_cpg.png", trajs)
    (out / "basic_cpg.json").write_text(
        json_text({"seconds": args.seconds, "seed": args.seed, "settings": args.set, "rows": rows}, indent=1)
    )
    lines = [
        "| case | frequency (Hz) | paper (Hz) | phase differences (rad) | paper (rad) | speed (cm/s) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        ph = ", ".join(f"{p:.2f}" for p in r["phase_rad"]) or "-"
        pp = "-" if r["paper_phase_rad"] is None else f"{r['paper_phase_rad']:.2f}"
        lines.append(
            f"| {r['case']} | {r['frequency_hz']:.2f} | {r['paper_frequency_hz']:.2f} | {ph} | {pp} | "
            f"{r['speed_cm_s']:.2f} |"
        )
    (out / "basic_cpg.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    script(main)
