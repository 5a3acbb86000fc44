"""Do the same genomes walk the same on every backend? Each file's genomes (a best.json's one, or a
genomes.json's set) are evaluated under the same settings and MJCF on each of ``--backends`` (the first
is the reference: by default MuJoCo C, the cpu backend, float64); the table gives median fitness and
speed per backend and the median per-genome change against the reference (``fidelity.compare``: a
backend that moves either by more than 5% does not keep the gaits), and the set's own spread on the
reference (its genomes with the initial CPG states moved by one part in a million): a set whose own
spread exceeds 5% is chaotic, and no backend is judged on it.

  python experiments/backend_replay.py --best A/best.json [B/best.json ...] --settings calibrated --out DIR
  python experiments/backend_replay.py --best mtran_jax/gaits/four_legged.json --backends cpu warp mjx
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import backends, settings
from mtran_jax.cli import Parser, at_least, fidelity, script
from mtran_jax.jsonfile import json_text


def summary(r: dict) -> dict:
    med = {"fitness": float(np.median(r["fitness"])), "speed_cm_s": 100 * float(np.median(r["speed"]))}
    med["frequency_hz"] = float(np.median(r["frequency"]))
    return med | {"valid": all(r["valid"]), "raw": r}


def main(argv=None) -> dict:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--best", nargs="+", type=Path, required=True, help="best.json or genomes.json files")
    ap.add_argument(
        "--backends", nargs="+", choices=backends.NAMES, default=["cpu", "mjx"], help="the first: reference"
    )
    ap.add_argument("--top", type=at_least(1), default=None, help="the first N genomes of a genomes.json")
    ap.add_argument("--settings", default=None, help="the settings file or preset the genomes evolved under")
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--out", type=Path, default=Path("runs/backend_replay"))
    args = ap.parse_args(argv)
    ref_name, others = args.backends[0], args.backends[1:]
    rows = []
    for path in args.best:
        morph, best, g = fidelity.load_genomes(path, args.top)
        base = settings.load(args.settings, saved=best.get("settings"))
        cfg = settings.override(base, {"episode.seconds": args.seconds})
        ref, jitter = fidelity.evaluate_sets(morph, cfg, [g, fidelity.jittered(g)], ref_name)
        runs = {ref_name: summary(ref)} | {b: summary(fidelity.evaluate(morph, cfg, g, b)) for b in others}
        spread = fidelity.own_spread(ref, jitter)
        row = {
            "configuration": morph.name,
            "best": str(path),
            "genomes": int(g.weights.shape[0]),
            "recorded_fitness": best.get("fitness"),
            "device": jax.devices()[0].device_kind,
            "own_spread": spread,
        }
        for b in args.backends:
            row[b] = {k: v for k, v in runs[b].items() if k != "raw"}
        for i, a in enumerate(args.backends):  # every pair: the later against the earlier
            for b in args.backends[i + 1 :]:
                row[f"{b}_vs_{a}"] = fidelity.compare(runs[a]["raw"], runs[b]["raw"], spread if a == ref_name else None)
            row[a]["per_genome"] = {k: runs[a]["raw"][k] for k in ("fitness", "speed")}
        if others:  # signed change of the medians, the first other backend against the reference
            b, r = runs[others[0]], runs[ref_name]
            row["fitness_change"] = (b["fitness"] - r["fitness"]) / abs(r["fitness"])
            row["speed_change"] = (b["speed_cm_s"] - r["speed_cm_s"]) / abs(r["speed_cm_s"])
        rows.append(row)
        print(json_text(row), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"settings": args.settings, "seconds": args.seconds, "backends": args.backends, "rows": rows}
    (args.out / "backend_replay.json").write_text(json_text(doc, indent=1))
    head = "| config | genomes | recorded | own spread | " + " | ".join(f"{b}: fitness | cm/s" for b in args.backends)
    pairs = [(a, b) for i, a in enumerate(args.backends) for b in args.backends[i + 1 :]]
    head += "".join(f" | {b} vs {a}: fitness, speed (median per-genome change) | keeps" for a, b in pairs) + " |"
    lines = [head, "|" + "---|" * (4 + 2 * len(args.backends) + 2 * len(pairs))]
    keeps = {True: "yes", False: "no", None: "chaotic"}
    for r in rows:
        rec = "-" if r["recorded_fitness"] is None else f"{r['recorded_fitness']:.1f}"
        own = f"{100 * r['own_spread']['fitness']:.2f}%, {100 * r['own_spread']['speed']:.2f}%"
        cells = [r["configuration"], str(r["genomes"]), rec, own]
        cells += [f"{r[b]['fitness']:.1f} | {r[b]['speed_cm_s']:.1f}" for b in args.backends]
        for a, b in pairs:
            c = r[f"{b}_vs_{a}"]
            cells.append(f"{100 * c['median_rel_fitness_change']:.2f}%, {100 * c['median_rel_speed_change']:.2f}%")
            cells.append(keeps[c["keeps"]])
        lines.append("| " + " | ".join(cells) + " |")
    (args.out / "backend_replay.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return doc


if __name__ == "__main__":
    script(main)
