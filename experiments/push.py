"""What a sideways push costs a gait, and whether it gets back on its way (the ``perturb`` push, alone).

Each gait (a ``best.json``) runs on MuJoCo C under its own settings, unpushed and then pushed: a force
of each ``--forces`` N across the structure's x axis (world y, both signs) on its root block for
``--push-seconds``, starting at each of ``--starts`` times spread over the episode: the push of a
``perturb`` world (``mtran_jax/sim/worlds.py``), every other range 0, on a grid instead of drawn. Per
push: eq. 7's fitness and its share of the unpushed one, whether the structure ended on its side
(``playback.fell_over``, across the unpushed run's travel), the root block's height above the COM as
the push starts (where the force acts), and the COM's travel from the push's end to the episode's end
as a share of the unpushed run's over the same window (``after_share``: does it get back on its way?).
The same structure standing still (the position servo holding its start posture) takes the same forces:
the push a motionless body of this shape survives, and by bisection the largest it takes.

  python experiments/push.py --best mtran_jax/gaits/wheel_robust_best.json --forces 2.5 5 10 --out runs/push
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import settings
from mtran_jax.analysis.playback import fell_over, setup
from mtran_jax.cli import Parser, fidelity, script
from mtran_jax.errors import MtranError
from mtran_jax.jsonfile import json_text, read_json
from mtran_jax.run import runner
from mtran_jax.sim import simulate, worlds


def shove(root: int, force: np.ndarray, start: int, steps: int, control_dt: float):
    """``simulate.run``'s push: ``force`` (3,) N on body ``root`` over control steps [start, start + steps),
    as ``worlds.pushing`` applies a world's push on every backend."""

    def push(time: float, d) -> None:
        t = int(time / control_dt + 1e-9)  # the control step this physics step belongs to
        d.xfrc_applied[root, :3] = force if start <= t < start + steps else 0.0

    return push


def after(com: np.ndarray, step: int) -> float:
    """The COM's horizontal travel from control step ``step`` to the episode's end, m."""
    return float(np.linalg.norm(com[-1, :2] - com[step, :2]))


def episode_row(mjm, ep, g, force: float, side: int, start: int, steps: int, base: dict) -> dict:
    push = shove(worlds.root_body(mjm), np.array([0.0, side * force, 0.0]), start, steps, ep.control_dt)
    m, traj = simulate.run(mjm, ep, g, push=push)
    end = min(start + steps, ep.n_ctrl)
    free = mjm.body_jntadr[worlds.root_body(mjm)]  # the root's free joint: its qpos starts with its position
    q = traj.qpos[start - 1] if start else mjm.key("init").qpos  # the state as the push starts
    root_z = q[mjm.jnt_qposadr[free] + 2]
    share = float(m.fitness) / base["fitness"] if base["fitness"] > 0 else None
    nominal_after = after(base["com"], end)
    return {
        "force_N": force,
        "side": side,
        "start_s": start * ep.control_dt,
        "fitness": float(m.fitness),
        "share": share,
        "fell": fell_over(traj.qpos, traj.com, base["travel"]),
        "root_above_com_m": float(root_z - traj.com[start, 2]),
        "after_share": after(traj.com, end) / nominal_after if nominal_after > 1e-3 else None,
    }


def judge(path: Path, forces: list[float], starts: int, push_seconds: float, seconds: float | None = None) -> dict:
    _, best, g = fidelity.load_best(path)
    cfg = settings.load(saved=best.get("settings"), source=str(path))
    _, mjm, ep = setup(best["configuration"], seconds or cfg.episode.seconds, "normal", cfg)
    steps = max(1, int(round(push_seconds / ep.control_dt)))
    grid = np.linspace(0, ep.n_ctrl - steps, starts + 2)[1:-1].round().astype(int)  # inside, evenly
    m, traj = simulate.run(mjm, ep, g)
    base = {"fitness": float(m.fitness), "com": traj.com, "fell": fell_over(traj.qpos, traj.com)}
    base["travel"] = traj.com[-1, :2] - traj.com[0, :2]  # falls are judged across the unpushed run's travel
    rows = [episode_row(mjm, ep, g, f, s, int(t), steps, base) for f in forces for s in (1, -1) for t in grid]

    hold = np.tile(mjm.key("init").qpos[ep.qadr], (ep.n_ctrl, 1))  # the servo holds the start posture

    def stands(f: float) -> bool:  # the structure at rest, pushed as the first grid start
        push = shove(worlds.root_body(mjm), np.array([0.0, f, 0.0]), int(grid[0]), steps, ep.control_dt)
        _, still = simulate.run(mjm, ep, playback=hold, push=push)
        return not fell_over(still.qpos, still.com, base["travel"])

    standing = [{"force_N": f, "fell": not stands(f)} for f in [0.0, *forces]]
    lo, hi = bracket(stands, standing)
    return {
        "best": str(path),
        "configuration": best["configuration"] if isinstance(best["configuration"], str) else "custom",
        "unpushed": {"fitness": base["fitness"], "fell": base["fell"]},
        "per_force": {str(f): summary([r for r in rows if r["force_N"] == f]) for f in forces},
        "standing": standing,
        "standing_takes_N": lo,  # at rest it stands this push (with none of the forces falling, at least this)
        "standing_falls_N": hi,  # and falls at this one (None: no force given topples it)
        "pushes": rows,
    }


def bracket(stands, standing: list[dict], halvings: int = 6) -> tuple[float | None, float | None]:
    """(the largest push it takes, the smallest it falls at), N: from the forces tried (``standing``),
    narrowed by bisection with ``stands(force) -> bool``; None where no force tried stands (it falls
    unpushed) or none falls."""
    fallen = sorted(s["force_N"] for s in standing if s["fell"])
    hi = fallen[0] if fallen else None
    lo = max((s["force_N"] for s in standing if not s["fell"] and (hi is None or s["force_N"] < hi)), default=None)
    if lo is not None and hi is not None:
        for _ in range(halvings):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if stands(mid) else (lo, mid)
    return lo, hi


def summary(rows: list[dict]) -> dict:
    """A force's pushes in numbers: the median share, how many keep 80% of the fitness, fall, roll on."""
    share = np.array([np.nan if r["share"] is None else r["share"] for r in rows])
    on = np.array([np.nan if r["after_share"] is None else r["after_share"] for r in rows])
    return {
        "pushes": len(rows),
        "median_share": float(np.nanmedian(share)) if np.isfinite(share).any() else None,
        "kept_80": int(np.sum(share >= 0.8)),
        "fell": int(sum(r["fell"] for r in rows)),
        "median_after_share": float(np.nanmedian(on)) if np.isfinite(on).any() else None,
    }


def plot(path: Path, doc: dict, labels: list[str]) -> None:
    """Per force (columns) each push's share of the unpushed fitness against its start time (top) and
    against the root block's height above the COM as it starts (bottom); x: it fell, o: it stayed up."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    forces = list(doc["gaits"][0]["per_force"])
    fig, axes = plt.subplots(2, len(forces), figsize=(3.2 * len(forces), 6), dpi=100, sharey=True, squeeze=False)
    for k, (g, label) in enumerate(zip(doc["gaits"], labels, strict=True)):
        colour = f"C{k}"
        for c, f in enumerate(forces):
            rows = [r for r in g["pushes"] if str(r["force_N"]) == f and r["share"] is not None]
            for fell, marker in ((False, "o"), (True, "x")):
                mine = [r for r in rows if r["fell"] == fell]
                kw = {"color": colour, "marker": marker, "linestyle": "none", "alpha": 0.8}
                axes[0, c].plot([r["start_s"] for r in mine], [r["share"] for r in mine], **kw)
                axes[1, c].plot([r["root_above_com_m"] for r in mine], [r["share"] for r in mine], **kw)
            axes[0, c].plot([], [], color=colour, marker="o", linestyle="none", label=label)
            axes[0, c].set_title(f"{float(f):g} N for {doc['push_seconds']:g} s")
    for ax in axes[1]:
        ax.axvline(0.0, color="0.6", linewidth=0.8)
        ax.set_xlabel("root block above the COM at the push (m)")
    for ax in axes[0]:
        ax.set_xlabel("push starts (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel("share of the unpushed fitness")
    axes[0, -1].legend(fontsize=7, title="x fell, o stayed up", title_fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None) -> dict:
    runner.cpu_only()  # MuJoCo C only
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--best", type=Path, nargs="+", help="best.json of each gait")
    ap.add_argument("--labels", nargs="+", help="a name per gait for the plot (default: its file)")
    ap.add_argument("--replot", type=Path, help="draw push.png again from a push.json, beside it")
    ap.add_argument("--forces", type=float, nargs="+", default=[2.5, 5.0, 10.0], help="N, each pushed both ways")
    ap.add_argument("--starts", type=int, default=10, help="push start times, spread evenly over the episode")
    ap.add_argument("--push-seconds", type=float, default=0.2)
    ap.add_argument("--seconds", type=float, default=None, help="episode length (default: the gait's own)")
    ap.add_argument("--out", type=Path, default=Path("runs/push"))
    args = ap.parse_args(argv)
    if args.replot:
        doc = read_json(args.replot)
        if not isinstance(doc, dict) or not isinstance(doc.get("gaits"), list) or not doc["gaits"]:
            raise MtranError(f"{args.replot}: not a push.json (no 'gaits')")
        plot(args.replot.with_suffix(".png"), doc, args.labels or [g["best"] for g in doc["gaits"]])
        return doc
    if not args.best:
        ap.error("--best (or --replot) is required")
    labels = args.labels or [str(p) for p in args.best]
    if len(labels) != len(args.best):
        ap.error(f"--labels: {len(labels)} names for {len(args.best)} gaits")
    bad_seconds = args.seconds is not None and args.seconds <= 0
    if args.starts < 1 or args.push_seconds <= 0 or min(args.forces) <= 0 or bad_seconds:
        ap.error("--starts must be >= 1; --push-seconds, --seconds and every --forces value > 0")
    args.out.mkdir(parents=True, exist_ok=True)
    gaits = [judge(p, args.forces, args.starts, args.push_seconds, args.seconds) for p in args.best]
    doc = {"push_seconds": args.push_seconds, "starts": args.starts, "gaits": gaits}
    (args.out / "push.json").write_text(json_text(doc, indent=1))
    plot(args.out / "push.png", doc, labels)
    for g in gaits:
        stood = ", ".join(f"{s['force_N']:g} N {'falls' if s['fell'] else 'stands'}" for s in g["standing"][1:])
        takes, falls = g["standing_takes_N"], g["standing_falls_N"]
        limit = "falls unpushed" if takes is None else f"takes {takes:.2f} N"
        limit += "" if falls is None or takes is None else f", falls at {falls:.2f} N"
        print(f"{g['best']}: unpushed {g['unpushed']['fitness']:.1f}; standing still: {stood} ({limit})")
        for f, s in g["per_force"].items():
            after_txt = "n/a" if s["median_after_share"] is None else f"{100 * s['median_after_share']:.0f}%"
            share_txt = "n/a" if s["median_share"] is None else f"{100 * s['median_share']:.0f}%"
            print(
                f"  {f} N: median share {share_txt}, {s['kept_80']}/{s['pushes']} keep 80%, {s['fell']} fell, "
                f"rolls on {after_txt} of its unpushed travel after the push"
            )
    return doc


if __name__ == "__main__":
    script(main)
