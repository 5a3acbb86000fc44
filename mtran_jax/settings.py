"""Settings: every constant of the paper in one namespaced tree (Tables I and III).

The tree is plain JSON (``defaults.json`` in the package); keys are ``namespace.name``
(``cpg.a`` is the CPG coupling gain, ``fitness.a`` the length weight of eq. 7).
A run freezes its tree and saves it beside its checkpoints.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import json
import math
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

from .backends import CHOICES as BACKENDS
from .errors import MtranError
from .ranges import INT32, MAGNITUDE, RANGES
from .registry import Registry
from .settings_doc import DOC

Settings = dict[str, dict[str, Any]]

EVOSAX = "evosax:"  # run.optimizer evosax:NAME
CHOICES = {  # the settings with a fixed set of values; the CLI offers the same
    "physics.integrator": ("euler", "implicitfast", "rk4", "implicit"),
    "physics.solver": ("newton", "cg"),
    "physics.collision": ("mesh", "box"),
    "physics.root": ("first", "centre"),
    "physics.terrain": ("normal", "sticky", "slippery", "uneven", "slope_up", "slope_down"),
    "episode.heading": ("free", "fixed"),
    "ga.network": ("global", "local"),
    "run.optimizer": ("ga", "es"),  # or evosax:NAME (any evosax strategy, the evosax extra)
    "run.backend": BACKENDS,
    "fitness.replica_stat": ("mean", "min", "q10", "q25", "q50", "q75"),  # over the replicas' fitness
    "sensory.inputs": ("none", "attitude", "gyro", "attitude_gyro"),  # what each CPG feels of its block
    "sensory.start": ("random", "zero"),  # the first generation's sensor weights
}
SENSOR_AXES = 3  # each input is a 3-axis reading in the block's frame


def _default_tree() -> Settings:
    """The default tree as JSON (``defaults.json``)."""
    text = resources.files("mtran_jax").joinpath("defaults.json").read_text()
    return json.loads(text)


def defaults() -> Typed:
    """The default settings (Table I, Table III and our documented choices)."""
    return _make(_default_tree())


class _Derived(Mapping):
    """What every settings object also is: a read-only mapping of its JSON tree (``t["ga"]["population"]``,
    what a run saves) and the values derived from several settings."""

    @property
    def tree(self) -> Settings:
        """The JSON tree (a copy: the settings stay as they were made)."""
        return copy.deepcopy(self._tree)

    def __getitem__(self, ns: str):
        return MappingProxyType(self._tree[ns])

    def __iter__(self):
        return iter(self._tree)

    def __len__(self) -> int:
        return len(self._tree)

    def __eq__(self, other) -> bool:
        return isinstance(other, Mapping) and self._tree == _plain(other)

    def __hash__(self) -> int:
        return hash(json.dumps(self._tree, sort_keys=True))

    @property
    def survivors(self) -> int:
        """floor(s_rate * population), at least 2 (Table I s_rate)."""
        return _survivors(self._tree)

    @property
    def substeps(self) -> int:
        """Physics steps per 15 ms control step."""
        return int(round(self.episode.control_dt / self.physics.timestep))

    @property
    def control_steps(self) -> int:
        """Control steps per episode (1000 for 15 s at 15 ms)."""
        return _control_steps(self._tree)

    @property
    def sensor_inputs(self) -> tuple[str, ...]:
        """The body signals each CPG feels (``sensory.inputs``): () for the paper's CPG."""
        inputs = self.sensory.inputs
        return () if inputs == "none" else tuple(inputs.split("_"))

    def population(self, optimizer: str) -> tuple[str, int]:
        """(the setting, its value): the population of ``optimizer`` (each optimizer has its own)."""
        key = "evosax.population" if optimizer.startswith(EVOSAX) else "ga.population"
        key = "es.population" if optimizer == "es" else key
        return key, self._tree[key.split(".")[0]]["population"]


def _typed_classes() -> tuple[type, dict[str, type]]:
    """Frozen dataclasses generated from defaults.json: one per namespace (its keys, typed by their
    default values, each field's metadata its ``doc`` and ``range``), and ``Typed`` holding one of each
    and the checked tree it was made from (``_tree``; ``tree`` gives a copy: the JSON a run saves)."""

    def field(key: str, v) -> tuple:  # each field with its meaning and its range or choices
        allowed = CHOICES.get(key) or RANGES.get(key, (None, ""))[1]
        return key.split(".")[1], type(v), dataclasses.field(metadata={"doc": DOC[key], "range": allowed})

    per = {
        ns: dataclasses.make_dataclass(ns.title(), [field(f"{ns}.{k}", v) for k, v in keys.items()], frozen=True)
        for ns, keys in _default_tree().items()
    }
    tree = ("_tree", dict, dataclasses.field(repr=False, compare=False))
    return dataclasses.make_dataclass("Typed", [*per.items(), tree], bases=(_Derived,), frozen=True, eq=False), per


Typed, _NAMESPACES = _typed_classes()


def _make(tree: Settings) -> Typed:
    """The checked tree as frozen, typed namespaces (``t.ga.population``)."""
    validate(tree)
    return Typed(**{ns: cls(**tree[ns]) for ns, cls in _NAMESPACES.items()}, _tree=copy.deepcopy(tree))


def typed(tree: Settings | Typed) -> Typed:
    """A tree (``{namespace: {key: value}}``; keys it lacks take their defaults) as a settings object,
    checked once; handed one, it returns it as it is. Every function of this module that makes settings
    returns one."""
    return tree if isinstance(tree, Typed) else override(tree, {})


def _plain(x: Any) -> Any:
    """A mapping of mappings as plain dicts."""
    return {k: _plain(v) for k, v in x.items()} if isinstance(x, Mapping) else x


def _tree(x: Settings | Typed) -> Settings:
    """The JSON tree of settings given either way."""
    return x._tree if isinstance(x, Typed) else x


def _coerce(key: str, value: Any, default: Any) -> Any:
    if isinstance(default, bool):
        if isinstance(value, str):
            if value.lower() in ("true", "1", "yes"):
                return True
            if value.lower() in ("false", "0", "no"):
                return False
        elif isinstance(value, bool):
            return value
        raise MtranError(f"setting {key}: expected true or false, got {value!r}")
    if isinstance(default, int):
        try:
            out = int(value) if not isinstance(value, float) else None
        except (TypeError, ValueError):
            out = None
        if out is None or isinstance(value, bool):
            raise MtranError(f"setting {key}: expected an integer, got {str(value)[:40]!r}")
        if not -INT32 <= out < INT32:
            raise MtranError(f"setting {key}: {str(out)[:40]} is out of range (|value| < 2^31)")
        return out
    if isinstance(default, float):
        try:
            if isinstance(value, bool):
                raise ValueError
            out = float(value)
        except (TypeError, ValueError, OverflowError):
            raise MtranError(f"setting {key}: expected a number, got {str(value)[:40]!r}") from None
        if not math.isfinite(out):
            raise MtranError(f"setting {key}: must be a finite number, got {value!r}")
        return out
    if not isinstance(value, str | int | float):
        raise MtranError(f"setting {key}: expected a word, got {type(value).__name__}")
    value = str(value)
    if key == "run.optimizer" and value.startswith(EVOSAX):  # the strategy's name is checked where it is made
        if not value[len(EVOSAX) :].isidentifier():
            raise MtranError(f"setting {key}: {value!r}: expected {EVOSAX}NAME, NAME an evosax strategy (CMA_ES, ...)")
        return value
    if key in CHOICES and value not in CHOICES[key]:
        raise MtranError(f"setting {key}: {value!r} is not one of {', '.join(CHOICES[key])}")
    return value


def _set(tree: Settings, key: str, value: Any) -> None:
    ns, _, name = key.partition(".")
    if ns not in tree or not name or name not in tree[ns]:
        known = sorted(f"{n}.{k}" for n in tree for k in tree[n])
        low = key.lower()  # keys are lower case: GA.S_RATE means ga.s_rate
        close = (
            [low]
            if low in known
            else [k for k in known if low and (k.split(".")[-1] == low.split(".")[-1] or k.startswith(low))]
        )
        close = close or difflib.get_close_matches(low, known, n=3, cutoff=0.75)  # a misspelling
        hint = f" (did you mean {', '.join(close[:3])}?)" if close else ""
        raise MtranError(f"unknown setting {key!r}{hint}")
    tree[ns][name] = _coerce(key, value, tree[ns][name])


def override(tree: Settings | Typed, pairs: dict[str, Any] | list[str]) -> Typed:
    """Returns a copy of ``tree`` with ``{"ns.key": value}`` or ``["ns.key=value"]`` applied.

    Keys that ``tree`` lacks (a tree saved by an older version) take their default values; a key this
    version does not know (a newer version's, or a hand edit) or a value of the wrong type is refused."""
    base, tree = _default_tree(), _tree(tree)
    if not isinstance(tree, dict):
        raise MtranError(f"settings: expected {{namespace: {{key: value}}}}, got {type(tree).__name__}")
    out = copy.deepcopy(base)
    for ns, d in tree.items():
        if ns not in base or not isinstance(d, dict):
            raise MtranError(f"settings: unknown namespace {str(ns)[:40]!r} (known: {', '.join(sorted(base))})")
        for k, v in d.items():
            if k not in base[ns]:
                raise MtranError(f"setting {ns}.{str(k)[:40]}: not a setting of this version of mtran_jax")
            out[ns][k] = _coerce(f"{ns}.{k}", copy.deepcopy(v), base[ns][k])
    if isinstance(pairs, list):
        items = []
        for p in pairs:
            if "=" not in p:
                raise MtranError(f"--set {p!r}: expected KEY=VALUE, e.g. ga.population=50")
            k, _, v = p.partition("=")
            items.append((k.strip(), v.strip()))
    else:
        items = list(pairs.items())
    for k, v in items:
        _set(out, k, v)
    return _make(out)


PRESETS = Registry("settings_presets", "settings preset")  # the shipped partial trees, and any registered


def presets() -> list[str]:
    return PRESETS.names()


def from_file(path: str | Path, base: Settings | Typed | None = None) -> Typed:
    """Reads a (partial) settings tree from JSON, on top of ``base`` (default: defaults).

    ``path`` is the name of a preset (shipped, e.g. ``calibrated``, or registered), else a file: a
    settings tree, or a run's config.json or best.json (the settings it saved). Keys starting with
    ``_`` are comments.
    """
    data = PRESETS.load(path)
    if isinstance(data, dict) and {"configuration", "settings"} <= set(data) and isinstance(data["settings"], dict):
        data = data["settings"]  # a run's own file: the same settings again
    if isinstance(data, dict):
        data = {k: v for k, v in data.items() if not k.startswith("_")}
    return _apply(_default_tree() if base is None else base, data, f"settings file {path}")


def complete(cfg: Any, pairs: dict[str, Any] | None = None) -> Typed:
    """Whole, checked settings from what a caller of the API gives: None (the defaults), a tree or part of
    one (``{namespace: {key: value}}``, every key known, every value checked), or a preset or file;
    ``pairs`` (``{"ns.key": value}``) on top."""
    if isinstance(cfg, str | Path):
        cfg = from_file(cfg)
    elif cfg is None:
        cfg = defaults()
    elif not isinstance(cfg, Typed):
        cfg = _apply(_default_tree(), cfg, "settings")
    return override(cfg, pairs) if pairs else cfg


def _apply(tree: Settings | Typed, data: Any, source: str) -> Typed:
    """``tree`` with a partial tree ``data`` on top; a malformed one is one line naming ``source``."""
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise MtranError(f"{source}: expected {{namespace: {{key: value}}}}")
    known = _default_tree()
    unknown = sorted(set(data) - set(known))
    if unknown:  # an empty namespace of a misspelt name would otherwise pass unseen
        raise MtranError(f"{source}: unknown namespace {unknown[0]!r} (known: {', '.join(sorted(known))})")
    return override(tree, {f"{ns}.{k}": v for ns, d in data.items() for k, v in d.items()})


def load(path: str | Path | None = None, saved: Settings | None = None, source: str = "", pairs=None) -> Typed:
    """The settings a script runs under: ``path`` (a file or shipped preset) if given, else a tree a run
    saved (completed with defaults for keys it lacks; a bad one is named by ``source``), else the
    defaults; ``pairs`` (``{"ns.key": value}``) on top."""
    if path:
        t = from_file(path)
    elif saved is None:
        t = defaults()
    else:
        try:
            t = override(saved, {})
        except MtranError as e:
            raise MtranError(f"{source}: {e}" if source else str(e)) from None
    return override(t, pairs) if pairs else t


def _relations(tree: Settings) -> list[tuple[bool, str, str]]:
    """Rules between settings: (holds, key, what it asks)."""
    ga, ep, dt = tree["ga"], tree["episode"], tree["physics"]["timestep"]
    steps = ep["control_dt"] / dt
    return [
        (tree["module"]["shrink"] >= 0, "module.shrink", "must not be negative"),
        (tree["cpg"]["u_min"] < tree["cpg"]["u_max"], "cpg.u_min", "must be under cpg.u_max (the range of u at t = 0)"),
        (tree["cpg"]["v_min"] < tree["cpg"]["v_max"], "cpg.v_min", "must be under cpg.v_max (the range of v at t = 0)"),
        (tree["module"]["shrink"] < tree["module"]["pitch"] / 4, "module.shrink", "must be under module.pitch / 4"),
        (  # migration on: the migrants replace the last children, so they must be fewer than the survivors
            tree["island"]["interval"] == 0 or tree["island"]["migrants"] < _survivors(tree),
            "island.migrants",
            f"must be under the survivors ({_survivors(tree)}) when island.interval > 0",
        ),
        (
            ga["population"] - _survivors(tree) >= 1,
            "ga.population",
            f"{ga['population']} leaves no place for children with ga.s_rate={ga['s_rate']}",
        ),
        (dt <= ep["control_dt"], "physics.timestep", "must be at most episode.control_dt (one step per control step)"),
        (
            _control_steps(tree) >= 1,
            "episode.seconds",
            f"{ep['seconds']} s is under one control step (episode.control_dt = {ep['control_dt']} s)",
        ),
        (steps <= 1000, "physics.timestep", f"{steps:.3g} physics steps per control step (at most 1000)"),
        (
            tree["fitness"]["replicas"] == 1 or tree["perturb"]["push_seconds"] <= ep["seconds"],
            "perturb.push_seconds",
            f"must be at most episode.seconds ({ep['seconds']}) when fitness.replicas > 1",
        ),
        (
            tree["perturb"]["push_force"] == 0 or tree["perturb"]["push_accel"] == 0,
            "perturb.push_accel",
            "set perturb.push_force=0 with it (the push is a force or an acceleration, not both)",
        ),
        (
            abs(steps - round(steps)) <= 1e-6,
            "physics.timestep",
            f"must divide episode.control_dt ({ep['control_dt']}) into whole substeps",
        ),
    ]


def validate(tree: Settings) -> None:
    """Refuses impossible values with a line naming the key: each setting's range, then the rules
    between settings."""
    for key, (ok, why) in RANGES.items():
        ns, k = key.split(".")
        v = tree[ns][k]
        if isinstance(v, float) and not abs(v) <= MAGNITUDE:  # 1e308 would overflow float32 to inf
            raise MtranError(f"setting {key}: {v:g} is out of range (|value| <= {MAGNITUDE:g})")
        if not ok(v):
            raise MtranError(f"setting {key}: {why}")
    for ok, key, why in _relations(tree):
        if not ok:
            raise MtranError(f"setting {key}: {why}")


def _survivors(tree: Settings) -> int:
    return max(2, int(tree["ga"]["s_rate"] * tree["ga"]["population"]))


def _control_steps(tree: Settings) -> int:
    return int(round(tree["episode"]["seconds"] / tree["episode"]["control_dt"]))


HEAD = """# Settings

Every setting: its key (`--set KEY=VALUE`, or `{namespace: {key: value}}` in a settings file), its
default, what it may be (a value outside is refused in one line; every number also keeps
|value| <= 1e12) and what it means. Written from the code (`python -m mtran_jax.settings >
docs/settings.md`: `mtran_jax/settings_doc.py`, `defaults.json`, `ranges.py`); a test keeps this page in
step with it.

"""


def page() -> str:
    """docs/settings.md: the settings as a Markdown table (key, default, range or choices, meaning)."""
    lines = ["| setting | default | may be | meaning |", "|---|---|---|---|"]
    for ns, keys in _default_tree().items():
        for k, v in keys.items():
            key = f"{ns}.{k}"
            allowed = ", ".join(CHOICES[key]) if key in CHOICES else RANGES.get(key, (None, ""))[1] or "any"
            allowed = "true or false" if isinstance(v, bool) else allowed
            lines.append(f"| `{key}` | {json.dumps(v)} | {allowed} | {DOC[key]} |")
    return HEAD + "\n".join(lines) + "\n"


if __name__ == "__main__":  # python -m mtran_jax.settings > docs/settings.md
    print(page(), end="")
