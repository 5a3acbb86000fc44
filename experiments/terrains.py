"""§IV-C-E: the real-time CPG controller against playback of its recorded joint angles, on every terrain.

For each evolved gait (a ``best.json``): the CPG runs on normal ground and its joint angles, one sample
per 15 ms control step, become the playback sequence (a position servo through the same motors); then
both controllers run on normal, sticky, slippery, uneven ground and up and down a slope. Per terrain
and controller: distance, speed, height climbed, heading change, failure (invalid, or ended on its
side) and the amplitude of the gait's widest joint (does the CPG change its step where the ground changes? Fig. 18).

  python experiments/terrains.py --best RUN/wheel/best.json RUN/thread/best.json --settings calibrated \
      --out runs/terrains [--seconds 15]
"""

from __future__ import annotations

from pathlib import Path

import mtran_jax  # noqa: F401
from mtran_jax import settings
from mtran_jax.analysis.playback import compare, setup, widest_joint
from mtran_jax.cli import Parser, fidelity, script
from mtran_jax.jsonfile import json_text
from mtran_jax.run import runner
from mtran_jax.sim import simulate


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
    ap.add_argument("--out", type=Path, default=Path("runs/terrains"))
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
        doc["gaits"].append({"best": str(path), "configuration": morph.name, "joint": name, "rows": rows})
        lines += table(morph.name, name, rows)
    (args.out / "terrains.json").write_text(json_text(doc, indent=1))
    (args.out / "terrains.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    script(main)
