"""``mtran simulate``: one episode of a genome (a best.json, its folder, or a random one) on MuJoCo C: its
metrics, trajectory, plot, video and robustness record."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import MtranError
from ..jsonfile import json_text, read_json
from .options import settings_from


def _read_genome_file(path: str) -> dict:
    from ..run.folder import best_file

    path = best_file(path, "--genome ")
    try:
        data = read_json(path)
    except MtranError as e:
        raise MtranError(f"--genome {e}") from None
    if not isinstance(data, dict):
        raise MtranError(f"--genome {path}: expected a best.json or a genome object")
    return data


def _load_genome(path: str, data: dict, num: int, cfg):
    from ..model import genome

    try:
        return genome.check_signals(genome.from_json(data.get("genome", data), num), genome.signals(cfg))
    except MtranError as e:  # name the file: "--genome F: weights must be -1, 0 or 1"
        raise MtranError(f"--genome {path}: {str(e).removeprefix('genome: ')}") from None


def _replay_structure(config, genome_file, data: dict):
    """The structure simulate runs: ``config``, else the one a best.json was evolved on (the copy it
    keeps, or the preset it names), and a note where the gait is replayed on another layout than its own."""
    from ..robot import morphology

    own = data.get("configuration")
    if isinstance(own, str):  # a best.json of an earlier version: the name of a preset or file
        try:
            own = morphology.read(own)
        except MtranError:
            own = None
    if config is None:
        if not genome_file:
            raise MtranError("give a configuration (a preset or a file), or a --genome best.json (it names its own)")
        if "modules" in data:
            f = genome_file
            raise MtranError(f"--genome {f}: a configuration, not a gait (run `mtran simulate {f}`)")
        if not isinstance(own, dict):
            hint = "(`mtran simulate CONFIG --genome ...`)"
            raise MtranError(f"--genome {genome_file}: names no configuration; give one too {hint}")
        return morphology.parse(own, f"--genome {genome_file}: its configuration"), None
    morph = morphology.load(config)
    if isinstance(own, dict) and morphology.layout(own) != morphology.layout(morph):
        return morph, f"note: {genome_file} was evolved on {own.get('name', 'another structure')}; replayed on {config}"
    return morph, None


def cmd_simulate(args) -> int:
    import jax
    import numpy as np

    from .. import settings as S
    from ..model import episode, genome
    from ..model import gait as analysis
    from ..robot import mjcf
    from ..sim import simulate

    if args.genome and args.seed is not None:
        raise MtranError("--seed draws a random genome: give it or --genome, not both")
    data = _read_genome_file(args.genome) if args.genome else {}
    saved = data.get("settings") if not args.settings else None  # a best.json replays under its run's settings
    base = S.load(saved=saved, source=f"--genome {args.genome}: its settings") if isinstance(saved, dict) else None
    cfg = settings_from(args, base)
    morph, note = _replay_structure(args.config, args.genome, data)
    mjm = mjcf.build_model(morph, cfg)
    ep = episode.make_episode(mjm, morph, cfg)
    if args.genome:
        g = _load_genome(args.genome, data, morph.num, cfg)
        if note:
            print(f"mtran simulate: {note}", file=sys.stderr)
    else:
        g = jax.tree.map(lambda x: x[0], genome.population(jax.random.PRNGKey(args.seed or 0), 1, morph.num, cfg))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise MtranError(f"--out {out}: cannot create ({e.strerror})") from None
    metrics, traj = simulate.run(mjm, ep, g)
    doc = {k: float(np.asarray(getattr(metrics, k))) for k in metrics._fields}
    doc["speed_cm_s"] = analysis.speed_cm_s(traj.com, ep.seconds) if doc["valid"] else float("nan")
    doc["robustness"] = _robustness(mjm, ep, g, cfg, data.get("seed", 0) if isinstance(data.get("seed"), int) else 0)
    (out / "metrics.json").write_text(json_text(doc, indent=1))  # a failed episode's terms: null
    _write_trajectory(out / "trajectory.csv", traj, morph.joint_names())
    analysis.plot_trajectory(out / "trajectory.png", traj, morph.joint_names(), f"{morph.name}")
    if not args.no_video:
        from ..analysis import render

        say = lambda s: print(f"mtran simulate: {s}", file=sys.stderr)  # noqa: E731
        render.video(mjm, traj.qpos[::4], out / "video.mp4", fps=17, say=say)
    print(json_text(doc))
    if not doc["valid"]:  # its files are written all the same: the trajectory shows where it went wrong
        print(
            "mtran simulate: error: the episode failed (non-finite physics, or past episode.com_height_limit or "
            f"episode.speed_limit): fitness {doc['fitness']:g}; its trajectory is in {out}",
            file=sys.stderr,
        )
        return 1
    return 0


def _write_trajectory(path: Path, traj, names: list[str]) -> None:
    """The trajectory as CSV: time, each joint's angle, CPG output and torque, the COM."""
    import numpy as np

    header = ["time_s", *[f"{n}_{k}" for k in ("angle", "output", "torque") for n in names], "com_x", "com_y", "com_z"]
    rows = np.column_stack([traj.time, traj.angles, traj.output, traj.torque, traj.com[1:]])
    np.savetxt(path, rows, delimiter=",", header=",".join(header), comments="", fmt="%.6g")


def _robustness(mjm, ep, g, cfg, seed: int) -> dict | None:
    """The gait's robustness record on the cpu backend (the worlds of the run's seed, ``robustness``)."""
    import jax
    import numpy as np

    from ..analysis import robustness
    from ..sim.cpu import CpuBackend

    sim = CpuBackend(mjm, ep)
    try:
        records = robustness.judge(sim, jax.tree.map(lambda x: np.asarray(x)[None], g), [seed], cfg, mjm, ep)
    finally:
        sim.close()
    if records:
        print(f"mtran simulate: robustness: {robustness.line(records[0])}", file=sys.stderr)
    return records[0] if records else None
