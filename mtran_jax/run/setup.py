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
from ..robot import morphology, tree
from ..sim import memory
from . import distributed
from . import folder as runfolder

RESUMABLE = {"ga.generations", "run.devices"}  # settings a resumed run may change


RESUMABLE |= {f"robustness.{k}" for k in ("worlds", "chaos", "chaos_scale")}  # what the report judges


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


@dataclasses.dataclass
class Setup:
    """What a run is made of, decided before anything is built."""

    config_data: dict
    cfg: S.Settings
    seeds: list[int]
    backend: str
    optimizer: str
    out: Path | None
    saved: dict | None = None  # a resumed run's config.json as it was on disk


def _resume_setup(resume, config, cfg, seeds, backend, optimizer, generations, held) -> Setup:
    """The run in ``resume``, with what the caller changed on top; anything that matters is refused."""
    out = Path(resume)
    if why := runfolder.not_a_run(out):
        raise MtranError(f"--resume {out}: {why}")
    frozen = read_json(out / "config.json")
    if distributed.is_primary():
        held.append(runfolder.Lock(out))
    if cfg is None:
        cfg_new = S.load(saved=frozen["settings"], source=f"--resume {out}: config.json")
    else:
        cfg_new = S.complete(cfg)
    if generations is not None:
        cfg_new = S.override(cfg_new, {"ga.generations": generations})
    if config is not None and morphology.layout(config) != morphology.layout(frozen["configuration"]):
        raise MtranError(f"--resume {out}: the run was made with another configuration than {config}")
    new = _frozen(
        frozen["configuration"],
        cfg_new,
        S.check_seeds(seeds) if seeds else frozen["seeds"],
        backend or frozen["backend"],
        optimizer or frozen["optimizer"],
    )
    diffs = _differences(frozen, new)
    if diffs:
        raise MtranError(f"--resume {out}: the run was made with other values of {', '.join(diffs)}")
    return Setup(frozen["configuration"], cfg_new, frozen["seeds"], frozen["backend"], frozen["optimizer"], out, frozen)


def _new_setup(config, out, cfg, seeds, backend, optimizer, generations, force, held) -> Setup:
    """A new run: everything checked (structure, settings, memory) before its folder is made."""
    cfg = S.complete(cfg)
    if generations is not None:
        cfg = S.override(cfg, {"ga.generations": generations})
    config_data = morphology.read(config if config is not None else "four_legged")
    t = S.typed(cfg)
    seeds = S.check_seeds(seeds if seeds is not None else [t.run.seed])
    optimizer = optimizer or t.run.optimizer
    optimizers.check(optimizer)
    morph = morphology.parse(config_data, _source(config_data, config))
    tree.check_depth(morph, tree.tree_root(morph, t.physics.root), t.physics.root)
    memory.check(morph.num, cfg, len(seeds), optimizer)
    if out is not None:
        out = Path(out)
        if distributed.is_primary():
            held.append(runfolder.claim(out))
            runfolder.prepare(out, force)
    return Setup(config_data, cfg, seeds, backends.pick(backend or t.run.backend), optimizer, out)
