"""What a run is, decided before anything is built: a new run checked (structure, settings, memory) before
its folder is made, or a resumed one checked against its config.json; and its identity, the hash its
checkpoints carry."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import jax
import mujoco

from .. import _env, backends
from .. import settings as S
from ..errors import MtranError
from ..jsonfile import read_json
from ..optim import optimizers
from ..ranges import check_seeds
from ..robot import morphology, tree
from ..sim import memory
from . import distributed
from . import folder as runfolder

RESUMABLE = {"ga.generations", "run.devices"}  # settings a resumed run may change


RESUMABLE |= {f"robustness.{k}" for k in ("worlds", "chaos", "chaos_scale")}  # what the report judges
RESUMABLE |= {"robustness.select", "robustness.select_worlds"}  # the best gait is chosen from the final state


def _source(data: dict, config) -> str:
    """What a configuration's errors name: its name, else its file or preset."""
    return str(data.get("name", config if isinstance(config, str | Path) else "configuration"))


def versions() -> dict:
    import optax
    import orbax.checkpoint as ocp

    from .. import __version__

    return {
        "mtran_jax": __version__,
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "optax": optax.__version__,
        "orbax": getattr(ocp, "__version__", "?"),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),  # --xla_gpu_deterministic_ops: a repeatable GPU run
    }


def _frozen(config_data: dict, cfg, seeds, backend, optimizer) -> dict:
    return {
        "configuration": config_data,
        "settings": cfg,
        "seeds": list(seeds),
        "backend": backend,
        "optimizer": optimizer,
        "deterministic": _env.deterministic(),  # XLA's deterministic GPU ops in force
        "versions": versions(),
    }


def identity(frozen: dict, legacy: bool = False, empty: bool = False) -> str:
    """A run's identity: a hash of what it was made with (structure, settings but those a resume may
    change, seeds, backend, optimizer); its checkpoints carry it and no other run adopts them. Settings
    at their default value are left out, and so are namespaces left empty, so a version that adds a
    setting or a namespace keeps every run's identity. Runs of earlier versions carry older hashes,
    accepted on resume: ``empty``, the empty namespaces of their config.json kept; ``legacy``, the hash
    of every setting."""
    import hashlib

    base = S.defaults()
    settings = {
        ns: {
            k: v
            for k, v in d.items()
            if f"{ns}.{k}" not in RESUMABLE and (legacy or k not in base.get(ns, {}) or v != base[ns][k])
        }
        for ns, d in frozen["settings"].items()
    }
    settings = settings if legacy or empty else {ns: d for ns, d in settings.items() if d}
    doc = {k: frozen.get(k) for k in ("configuration", "seeds", "backend", "optimizer")} | {"settings": settings}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def _differences(old: dict, new: dict) -> list[str]:
    diffs = []
    base = S.defaults()  # a key the old run lacks (older version) had its default value
    for ns in new["settings"]:
        for k, v in new["settings"][ns].items():
            key = f"{ns}.{k}"
            if key not in RESUMABLE and old["settings"].get(ns, {}).get(k, base.get(ns, {}).get(k)) != v:
                diffs.append(key)
    for key in ("configuration", "seeds", "backend", "optimizer"):
        if old.get(key) != new.get(key):
            diffs.append(key)
    return diffs


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """What a caller asks of a run (``evolve``'s keywords); everything is checked when the run is set up."""

    config: str | Path | dict | morphology.Morphology | None = None  # a preset, a file, decoded JSON
    out: str | Path | None = None  # the run folder (None: nothing written)
    cfg: S.Settings | S.Typed | str | Path | None = None  # settings: a tree or part of one, a preset or file
    seeds: list[int] | None = None  # None: run.seed
    backend: str | None = None  # None: run.backend
    optimizer: str | None = None  # None: run.optimizer
    resume: str | Path | None = None  # a run folder to continue
    generations: int | None = None  # ga.generations, also of a resumed run
    force: bool = False  # replace what a run left in ``out``
    time_limit: float | None = None  # seconds of wall time, then a checkpointed stop
    live: tuple[str, ...] = ()  # live curves beside metrics.jsonl ("tensorboard")
    progress: bool = False  # a progress bar
    outputs: bool = True  # the report: best.json, playback, plots, robustness
    video: bool = True  # the best gait's MP4 in the report


@dataclasses.dataclass
class Setup:
    """What a run is made of, decided before anything is built; ``t`` the run's settings, checked once."""

    config_data: dict
    t: S.Typed
    seeds: list[int]
    backend: str
    optimizer: str
    out: Path | None
    saved: dict | None = None  # a resumed run's config.json as it was on disk

    @property
    def cfg(self) -> S.Settings:
        """The settings as the JSON tree config.json keeps."""
        return self.t.tree


def _generations(spec: RunSpec) -> dict:
    return {} if spec.generations is None else {"ga.generations": spec.generations}


def given_settings(spec: RunSpec) -> S.Typed | None:
    """The settings the caller gave, whole and checked once, ``generations`` on top (None: a resumed run
    keeps its own)."""
    if spec.cfg is None and spec.resume is not None:
        return None
    return S.complete(spec.cfg, _generations(spec))


def _resume_setup(spec: RunSpec, given: S.Typed | None, held: list) -> Setup:
    """The run in ``spec.resume``, with what the caller changed on top; anything that matters is refused."""
    out = Path(spec.resume)
    if why := runfolder.not_a_run(out):
        raise MtranError(f"--resume {out}: {why}")
    frozen = read_json(out / "config.json")
    if distributed.is_primary():
        held.append(runfolder.Lock(out))
    t = given or S.load(saved=frozen["settings"], source=f"--resume {out}: config.json", pairs=_generations(spec))
    config = spec.config
    if config is not None and morphology.layout(config) != morphology.layout(frozen["configuration"]):
        raise MtranError(f"--resume {out}: the run was made with another configuration than {config}")
    new = _frozen(
        frozen["configuration"],
        t.tree,
        check_seeds(spec.seeds) if spec.seeds else frozen["seeds"],
        spec.backend or frozen["backend"],
        spec.optimizer or frozen["optimizer"],
    )
    diffs = _differences(frozen, new)
    if diffs:
        raise MtranError(f"--resume {out}: the run was made with other values of {', '.join(diffs)}")
    return Setup(frozen["configuration"], t, frozen["seeds"], frozen["backend"], frozen["optimizer"], out, frozen)


def _new_setup(spec: RunSpec, given: S.Typed, held: list) -> Setup:
    """A new run: everything checked (structure, settings, memory) before its folder is made."""
    t = given
    config = spec.config
    config_data = morphology.read(config if config is not None else "four_legged")
    seeds = check_seeds(spec.seeds if spec.seeds is not None else [t.run.seed])
    optimizer = spec.optimizer or t.run.optimizer
    optimizers.check(optimizer)
    morph = morphology.parse(config_data, _source(config_data, config))
    tree.check_depth(morph, tree.tree_root(morph, t.physics.root), t.physics.root)
    memory.check(morph.num, t, len(seeds), optimizer)
    out = spec.out
    if out is not None:
        out = Path(out)
        if distributed.is_primary():
            held.append(runfolder.claim(out))
            runfolder.prepare(out, spec.force)
    return Setup(config_data, t, seeds, backends.pick(spec.backend or t.run.backend), optimizer, out)
