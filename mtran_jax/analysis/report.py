"""What a finished run leaves in its folder: best.json, fitness.png, the best gait's
video and its playback sequence (CSV), replayed on MuJoCo C."""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from ..errors import WriteError
from ..jsonfile import json_text
from ..model import episode, genome
from ..model import gait as analysis
from ..robot import mjcf
from ..settings import Typed
from ..sim import simulate


def _fitness_of(cfg: Typed, selected: bool) -> str:
    """What a best.json's fitness is; ``selected``: the gait was chosen on validation worlds (a run of
    several processes skips the choice and reports the best so far)."""
    f, v = cfg.fitness, cfg.robustness.select_worlds
    if selected:  # the chosen gait's fitness is its validation score (analysis/select.py)
        return f"the {f.replica_stat} of eq. 7 over {v} validation worlds (robustness.select); replay_cpu: unperturbed"
    if f.replicas == 1:
        return "one episode (eq. 7)"
    worlds = f"{f.replicas} perturbed worlds (fitness.replicas)"
    return f"the {f.replica_stat} of eq. 7 over {worlds}; replay_cpu: the unperturbed world"


def write_run(out: Path, morph, config_data: dict, cfg: Typed, result, log, video: bool = True) -> None:
    """The run's report; best.json carries the configuration itself (``config_data``), so the gait
    replays without the file it came from (``mtran simulate --genome best.json``). A file that cannot
    be written (a full disk: PIL's, matplotlib's or our own OSError) is a WriteError naming it."""
    try:
        _write_run(out, morph, config_data, cfg, result, log, video)
    except OSError as e:
        raise WriteError(f"{e.filename or out}: cannot write the report ({e.strerror or e})") from None


def _sensory(cfg: Typed) -> dict | None:
    """What hardware needs to feel as the gait did: the inputs, their gains and the sensor weights' columns
    (``genome.sensor``, in CPG order); None for the paper's CPG."""
    inputs = cfg.sensor_inputs
    if not inputs:
        return None
    s = cfg.sensory
    return {
        "inputs": list(inputs),
        "gains": {i: getattr(s, f"{i}_gain") for i in inputs},
        "columns": [f"{i}_{a}" for i in inputs for a in "xyz"],
        "law": "f1 += sum_s gain_s sensor[i, s] signal[i, s]; f2 = -f1 (docs/model.md)",
    }


def _write_run(out: Path, morph, config_data: dict, cfg: Typed, result, log, video: bool) -> None:
    mjm = mjcf.build_model(morph, cfg)  # with connection sensors
    ep = episode.make_episode(mjm, morph, cfg)
    multi = len(result.best) > 1
    robust = [b.get("robustness") for b in result.best]
    labels = [f"seed {b['seed']}" for b in result.best]
    analysis.plot_fitness(out / "fitness.png", result.history, labels, morph.name, robust)
    for r, b in enumerate(result.best):
        folder = out / f"seed_{b['seed']}" if multi else out
        folder.mkdir(exist_ok=True)
        h = result.history[r]
        found = max(h, key=lambda x: x["best"]) if h else {}
        g = jax.tree.map(np.asarray, b["genome"])
        replay, traj = simulate.run(mjm, ep, g)
        if (b.get("selection") or {}).get("chosen"):  # a survivor of the last population: its metrics are the replay's
            found = {k: float(np.asarray(getattr(replay, k))) for k in replay._fields}
        doc = {
            "configuration": config_data,
            "seed": b["seed"],
            "fitness": b["fitness"],
            "fitness_of": _fitness_of(cfg, b.get("selection") is not None),
            "found_at_generation": found.get("generation"),
            "metrics": {k: found.get(k) for k in ("length", "width", "loss", "frequency", "speed")},
            "speed_cm_s": None if found.get("speed") is None else 100 * found["speed"],
            "replay_cpu": {k: float(np.asarray(getattr(replay, k))) for k in replay._fields},
            "stopped": result.stopped[r],
            "robustness": b.get("robustness"),  # fresh worlds and the chaos probe (analysis/robustness.py)
            "selection": b.get("selection"),  # the validation worlds' choice (analysis/select.py), None when off
            "genome": genome.to_json(g),
            "sensory": _sensory(cfg),
            "settings": cfg.tree,
        }
        (folder / "best.json").write_text(json_text(doc, indent=1))
        analysis.write_playback(
            folder / "playback.csv", traj.time, traj.angles, morph.joint_names(), traj.signals, cfg.sensor_inputs
        )
        analysis.plot_trajectory(folder / "gait.png", traj, morph.joint_names(), f"{morph.name}: best gait")
        if multi:
            analysis.plot_fitness(folder / "fitness.png", [h], [f"seed {b['seed']}"], morph.name, [robust[r]])
        if video and cfg.episode.seconds > 0:
            try:
                from . import render

                path = render.video(mjm, traj.qpos[::4], folder / "best_gait.mp4", fps=17, say=log)
                log(f"video: {path}")
            except Exception as e:  # rendering is optional: say why it was skipped
                log(f"video skipped: {e}")
