"""Does a setting keep the simulated gaits? A fixed set of genomes is evaluated under reference
settings and under changed ones; the per-genome relative change of fitness (eq. 7) and of speed
decides (a setting that moves either median by more than ``RULE`` is not a default). A set whose own
spread exceeds the rule (the same genomes with every initial CPG state moved by ``JITTER``, a change far
below anything physical, on the reference) is chaotic: the size of its change says nothing of the
setting, so it is reported with that spread and judged on validity alone.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import MtranError
from ..jsonfile import read_json
from ..model import episode, genome
from ..robot import mjcf, morphology
from ..run import folder, runner

RULE = 0.05  # a speed setting may move fitness or speed by at most 5% (the rule for a default)
JITTER = 1e-6  # relative change of the initial CPG states that measures a gait set's own spread


def load_genomes(path: str | Path, top: int | None = None) -> tuple[morphology.Morphology, dict, genome.Genome]:
    """(structure, the decoded file, genomes) of a genomes.json (physics_study) or a best.json; the
    file's "settings", where it has them, are the run's own."""
    doc = read_json(folder.best_file(path))
    if not isinstance(doc, dict) or "configuration" not in doc or not ({"genome", "weights"} & set(doc)):
        raise MtranError(f"{path}: neither a best.json ('genome') nor a genomes.json ('weights', 'init')")
    c = doc["configuration"]
    morph = morphology.parse(c, str(path)) if isinstance(c, dict) else morphology.load(c)
    if "genome" in doc:
        g = genome.from_json(doc["genome"], morph.num)
        g = jax.tree.map(lambda x: x[None], g)  # a population of one
    else:
        g = genome.from_json(doc, morph.num, batch=True)
    if top is not None:
        g = jax.tree.map(lambda x: x[:top], g)
    return morph, doc, g


def load_best(path: str | Path) -> tuple[morphology.Morphology, dict, genome.Genome]:
    """(structure, the decoded file, its one genome) of a run's best.json; a bad file is an MtranError."""
    morph, doc, g = load_genomes(path)
    if "genome" not in doc:
        raise MtranError(f"{path}: a genomes.json, not a best.json (one 'genome')")
    return morph, doc, jax.tree.map(lambda x: x[0], g)


def evaluate(morph: morphology.Morphology, cfg, genomes: genome.Genome, backend: str = "cpu") -> dict:
    """Fitness, speed (m/s), CPG frequency (Hz) and validity of each genome under ``cfg`` on ``backend``."""
    return evaluate_sets(morph, cfg, [genomes], backend)[0]


def evaluate_sets(morph: morphology.Morphology, cfg, sets: list[genome.Genome], backend: str = "cpu") -> list[dict]:
    """``evaluate`` of each genome set in turn on one build of ``backend`` (sets of one shape: one compile)."""
    mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
    sim = runner.make_backend(
        backend, mjm, episode.make_episode(mjm, morph, cfg), sizes=runner.pool_sizes(backend, mjm, cfg)
    )
    try:
        out = [jax.device_get(sim.evaluate(g)) for g in sets]
    finally:
        sim.close()
    keys = ("fitness", "speed", "frequency", "valid")
    return [{k: np.asarray(getattr(m, k)).tolist() for k in keys} for m in out]


def jittered(genomes: genome.Genome, eps: float = JITTER) -> genome.Genome:
    """The same genomes with every initial CPG state scaled by 1 + ``eps``."""
    return genomes._replace(init=genomes.init * jnp.float32(1 + eps))


def own_spread(ref: dict, jitter: dict) -> dict:
    """A gait set's own spread: the median per-genome change of fitness and speed between its
    evaluation (``ref``) and that of its ``jittered`` genomes under the same settings and backend;
    ``chaotic``: either exceeds RULE."""
    c = compare(ref, jitter)
    df, ds = c["median_rel_fitness_change"], c["median_rel_speed_change"]
    return {"fitness": df, "speed": ds, "chaotic": bool(df > RULE or ds > RULE)}


def compare(ref: dict, new: dict, spread: dict | None = None) -> dict:
    """Medians of ``new`` and of the per-genome relative change against ``ref``; ``keeps``: within RULE
    and no genome that was valid made invalid. Where the set's own ``spread`` says it is chaotic, only
    validity is judged: ``keeps`` is False if a valid genome was made invalid, else None. Medians are
    over the genomes valid in ``new`` (changes: valid in both); NaN where there are none."""
    valid, valid0 = np.array(new["valid"], bool), np.array(ref["valid"], bool)
    both = valid & valid0  # an invalid episode has the WORST fitness and a NaN speed: no change to take
    f, f0 = np.array(new["fitness"]), np.array(ref["fitness"])
    s, s0 = np.array(new["speed"]), np.array(ref["speed"])
    df, ds = (_median(np.abs(x - x0)[both] / np.abs(x0)[both]) for x, x0 in ((f, f0), (s, s0)))
    lost = int(np.sum(valid0 & ~valid))
    chaotic = bool(spread and spread["chaotic"])
    return {
        "median_fitness": _median(f[valid]),
        "median_speed_cm_s": 100 * _median(s[valid]),
        "median_rel_fitness_change": df,
        "median_rel_speed_change": ds,
        "valid": int(np.sum(new["valid"])),
        "keeps": (None if lost == 0 else False) if chaotic else bool(df <= RULE and ds <= RULE and lost == 0),
    } | ({"own_spread": spread} if spread else {})


def _median(x: np.ndarray) -> float:
    return float(np.median(x)) if x.size else float("nan")
