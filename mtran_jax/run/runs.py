"""A finished or stopped run, read back as named fields: ``runs.load(DIR)``.

For scripts and notebooks: the run's settings and structure, each seed's history, the best genomes
and the optimizer state of its newest readable checkpoint, without unpacking saved pytrees by position.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import jax
import numpy as np

from .. import settings as S
from ..errors import MtranError
from ..jsonfile import read_json
from ..model.genome import Genome
from ..optim import optimizers
from ..robot import morphology
from . import folder as runfolder


@dataclasses.dataclass(frozen=True)
class Run:
    path: Path
    configuration: dict  # the structure as the run read it
    settings: S.Typed  # frozen settings, completed with defaults for keys an older run lacks
    seeds: list[int]
    backend: str
    optimizer: str
    generation: int  # generations in the newest readable checkpoint (0: none)
    history: list[list[dict]]  # per seed, per generation: the metrics.jsonl rows
    best: list[dict | None]  # per seed: its best.json (genome as a Genome); None where the run wrote none
    best_genomes: Genome | None  # leading axis = seeds, the best so far per seed (from the checkpoint)
    best_fitness: np.ndarray | None  # (seeds,)
    state: Any  # the optimizer's state (GAState or ESState; leading axis = seeds), None without checkpoint
    warnings: list[str]  # damaged checkpoints skipped on the way

    def population(self, seed_index: int = 0) -> Genome:
        """The optimizer's current population of one seed (the GA's: survivors first, best first);
        ``seed_index`` counts the run's seeds from 0 (it is not the seed itself)."""
        if not -len(self.seeds) <= seed_index < len(self.seeds):
            raise MtranError(f"seed index {seed_index}: {self.path} has {len(self.seeds)} seed(s), {self.seeds}")
        if self.state is None:
            raise MtranError(f"{self.path}: no checkpoint, so no population")
        pop = getattr(self.state, "population", None)
        if pop is None:
            raise MtranError(f"{self.path}: the {self.optimizer} optimizer keeps no population")
        return jax.tree.map(lambda x: np.asarray(x[seed_index]), pop)


def _folders(path: Path, seeds: list[int]) -> list[Path]:
    return [path] if len(seeds) == 1 else [path / f"seed_{s}" for s in seeds]


def _history(folder: Path) -> list[dict]:
    f = folder / "metrics.jsonl"
    return runfolder.read_history(f) if f.exists() else []


def _best(folder: Path, num: int) -> dict | None:
    f = folder / "best.json"
    if not f.exists():
        return None
    from ..model.genome import from_json

    doc = read_json(f)
    return doc | {"genome": from_json(doc["genome"], num)}


def load(path: str | Path) -> Run:
    """The run in ``path`` (a run folder, or a ``--seeds`` folder holding seed_<S>/)."""
    from . import checkpoint, loop

    path = Path(path)
    if why := runfolder.not_a_run(path, {"configuration", "settings", "seeds"}):  # older runs: no optimizer
        raise MtranError(f"{path}: {why}")
    frozen = read_json(path / "config.json")
    cfg = S.load(saved=frozen["settings"], source=str(path / "config.json"))
    morph = morphology.parse(frozen["configuration"], str(path / "config.json"))
    seeds, opt_name = list(frozen["seeds"]), frozen.get("optimizer", "ga")
    history = [_history(f) for f in _folders(path, seeds)]
    best = [_best(f, morph.num) for f in _folders(path, seeds)]
    generation, state, warnings = 0, None, []
    if (path / "checkpoints").is_dir():
        ckpt = checkpoint.Checkpoints(path / "checkpoints")
        try:
            if ckpt.steps():
                like = loop.init_state(optimizers.make(opt_name, cfg, morph), seeds, morph.num)
                generation, state, meta, warnings = ckpt.restore(like)
                history = meta["history"]
        finally:
            ckpt.close()
    return Run(
        path=path,
        configuration=frozen["configuration"],
        settings=cfg,
        seeds=seeds,
        backend=frozen.get("backend", "cpu"),
        optimizer=opt_name,
        generation=generation,
        history=history,
        best=best,
        best_genomes=None if state is None else jax.tree.map(np.asarray, state.best),
        best_fitness=None if state is None else np.asarray(state.best_fitness),
        state=None if state is None else state.opt,
        warnings=warnings,
    )
