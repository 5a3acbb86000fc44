"""Settings: every constant of the paper in one namespaced tree (Tables I and III).

The tree is plain JSON (``defaults.json`` in the package); keys are ``namespace.name``
(``cpg.a`` is the CPG coupling gain, ``fitness.a`` the length weight of eq. 7).
A run freezes its tree and saves it beside its checkpoints.
"""

from __future__ import annotations

import copy
import json
import math
from importlib import resources
from pathlib import Path
from typing import Any

from .backends import CHOICES
from .errors import MtranError, decode_json, read_json

Settings = dict[str, dict[str, Any]]

_CHOICES = {
    "physics.integrator": ("euler", "implicitfast", "rk4", "implicit"),
    "physics.solver": ("newton", "cg"),
    "physics.collision": ("mesh", "box"),
    "physics.root": ("first", "centre"),
    "physics.terrain": ("normal", "sticky", "slippery", "uneven", "slope_up", "slope_down"),
    "episode.heading": ("free", "fixed"),
    "ga.network": ("global", "local"),
    "run.optimizer": ("ga", "es"),
    "run.backend": CHOICES,
}


def defaults() -> Settings:
    """The default tree (Table I, Table III and our documented choices)."""
    text = resources.files("mtran_jax").joinpath("defaults.json").read_text()
    return json.loads(text)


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
        if not -(2**31) <= out < 2**31:  # JAX's int32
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
    if key in _CHOICES and value not in _CHOICES[key]:
        raise MtranError(f"setting {key}: {value!r} is not one of {', '.join(_CHOICES[key])}")
    return value


def _set(tree: Settings, key: str, value: Any) -> None:
    ns, _, name = key.partition(".")
    if ns not in tree or not name or name not in tree[ns]:
        known = sorted(f"{n}.{k}" for n in tree for k in tree[n])
        close = [k for k in known if k.split(".")[-1] == key.split(".")[-1] or k.startswith(key)]
        hint = f" (did you mean {', '.join(close[:3])}?)" if close else ""
        raise MtranError(f"unknown setting {key!r}{hint}")
    tree[ns][name] = _coerce(key, value, tree[ns][name])


def override(tree: Settings, pairs: dict[str, Any] | list[str]) -> Settings:
    """Returns a copy of ``tree`` with ``{"ns.key": value}`` or ``["ns.key=value"]`` applied.

    Keys that ``tree`` lacks (a tree saved by an older version) take their default values."""
    out = copy.deepcopy(tree)
    for ns, d in defaults().items():
        for k, v in d.items():
            out.setdefault(ns, {}).setdefault(k, v)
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
    validate(out)
    return out


def presets() -> list[str]:
    """Names of the settings presets shipped in the package (``--settings NAME``)."""
    folder = resources.files("mtran_jax").joinpath("settings_presets")
    return sorted(p.name[: -len(".json")] for p in folder.iterdir() if p.name.endswith(".json"))


def from_file(path: str | Path, base: Settings | None = None) -> Settings:
    """Reads a (partial) settings tree from JSON, on top of ``base`` (default: defaults).

    ``path`` is a file, or the name of a shipped preset (``calibrated``). Keys starting with
    ``_`` are comments.
    """
    try:
        shipped = not Path(path).exists() and str(path) in presets()
    except OSError:
        shipped = False
    if shipped:
        text = resources.files("mtran_jax").joinpath("settings_presets", f"{path}.json").read_text()
        data = decode_json(text, f"settings preset {path}")
    else:
        try:
            missing = str(path) == "" or not Path(path).exists()
        except OSError:
            missing = True
        if missing:
            name = str(path)[:200] or "''"
            raise MtranError(f"settings file {name}: not found (shipped presets: {', '.join(presets())})")
        data = read_json(path)
    if isinstance(data, dict):
        data = {k: v for k, v in data.items() if not k.startswith("_")}
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise MtranError(f"settings file {path}: expected {{namespace: {{key: value}}}}")
    flat = {f"{ns}.{k}": v for ns, d in data.items() for k, v in d.items()}
    return override(base or defaults(), flat)


def load(path: str | Path | None = None, saved: Settings | None = None) -> Settings:
    """The tree a script runs under: ``path`` (a file or shipped preset) if given, else a tree a run
    saved (completed with defaults for keys it lacks), else the defaults."""
    if path:
        return from_file(path)
    return override(saved, {}) if saved is not None else defaults()


def validate(tree: Settings) -> None:
    """Refuses impossible values with a line naming the key."""
    ga = tree["ga"]
    checks = [
        (ga["population"] >= 4, "ga.population", "must be at least 4"),
        (0.0 < ga["s_rate"] < 1.0, "ga.s_rate", "must be in (0, 1)"),
        (0.0 <= ga["m_rate"] <= 1.0, "ga.m_rate", "must be in [0, 1]"),
        (0.0 <= ga["weight_mutation"] <= 1.0, "ga.weight_mutation", "must be in [0, 1]"),
        (ga["init_sigma"] >= 0.0, "ga.init_sigma", "must not be negative"),
        (ga["crossover_points"] >= 1, "ga.crossover_points", "must be at least 1"),
        (ga["generations"] >= 1, "ga.generations", "must be at least 1"),
        (ga["stop_window"] >= 2, "ga.stop_window", "must be at least 2"),
        (ga["stop_tolerance"] >= 0.0, "ga.stop_tolerance", "must not be negative"),
        (tree["physics"]["timestep"] > 0, "physics.timestep", "must be positive"),
        (tree["episode"]["seconds"] > 0, "episode.seconds", "must be positive"),
        (tree["episode"]["control_dt"] > 0, "episode.control_dt", "must be positive"),
        (tree["cpg"]["tau"] > 0 and tree["cpg"]["tau_prime"] > 0, "cpg.tau", "must be positive"),
        (tree["motor"]["no_load_speed"] > 0, "motor.no_load_speed", "must be positive"),
        (tree["motor"]["armature"] >= 0, "motor.armature", "must not be negative"),
        (tree["motor"]["stall_torque"] > 0, "motor.stall_torque", "must be positive"),
        (tree["motor"]["ctrl_limit"] > 0, "motor.ctrl_limit", "must be positive"),
        (tree["motor"]["servo_kp"] >= 0 and tree["motor"]["servo_kd"] >= 0, "motor.servo_kp", "must not be negative"),
        (tree["module"]["pitch"] > 0, "module.pitch", "must be positive"),
        (0 <= tree["module"]["shrink"] < tree["module"]["pitch"] / 4, "module.shrink", "must be in [0, pitch / 4)"),
        (
            min(tree["module"][k] for k in ("mass_active", "mass_passive", "mass_link")) > 0,
            "module.mass_active",
            "every module mass must be positive",
        ),
        (tree["physics"]["friction"] >= 0, "physics.friction", "must not be negative"),
        (tree["physics"]["ls_iterations"] >= 1, "physics.ls_iterations", "must be at least 1"),
        (tree["episode"]["com_height_limit"] > 0, "episode.com_height_limit", "must be positive"),
        (tree["episode"]["speed_limit"] > 0, "episode.speed_limit", "must be positive"),
        (tree["run"]["keep_checkpoints"] >= 1, "run.keep_checkpoints", "must be at least 1 (a run resumes from one)"),
        (
            tree["es"]["sigma"] > 0 and tree["es"]["learning_rate"] > 0,
            "es.sigma",
            "and es.learning_rate must be positive",
        ),
        (tree["undx"]["alpha"] >= 0 and tree["undx"]["beta"] >= 0, "undx.alpha", "and undx.beta must not be negative"),
        (tree["motor"]["damping"] >= 0, "motor.damping", "must not be negative"),
        (tree["motor"]["frictionloss"] >= 0, "motor.frictionloss", "must not be negative"),
        (tree["physics"]["iterations"] >= 1, "physics.iterations", "must be at least 1"),
        (tree["physics"]["unroll"] >= 1, "physics.unroll", "must be at least 1"),
        (tree["physics"]["contacts"] >= 0, "physics.contacts", "must not be negative (0: from the structure)"),
        (tree["physics"]["rows"] >= 0, "physics.rows", "must not be negative (0: from the structure)"),
        (tree["run"]["runs"] >= 1, "run.runs", "must be at least 1"),
        (tree["run"]["checkpoint_every"] >= 1, "run.checkpoint_every", "must be at least 1"),
        (tree["run"]["devices"] >= 0, "run.devices", "must not be negative (0: all local devices)"),
        (tree["island"]["interval"] >= 0, "island.interval", "must not be negative (0: no migration)"),
        (tree["island"]["migrants"] >= 0, "island.migrants", "must not be negative"),
        (  # migration on: the migrants replace the last children, so they must be fewer than the survivors
            tree["island"]["interval"] == 0 or tree["island"]["migrants"] < survivors(tree),
            "island.migrants",
            f"must be under the survivors ({survivors(tree)}) when island.interval > 0",
        ),
    ]
    for ok, key, why in checks:
        if not ok:
            raise MtranError(f"setting {key}: {why}")
    if ga["population"] - survivors(tree) < 1:
        raise MtranError(
            f"setting ga.population: {ga['population']} leaves no place for children with ga.s_rate={ga['s_rate']}"
        )
    if tree["physics"]["timestep"] > tree["episode"]["control_dt"]:
        raise MtranError(
            "setting physics.timestep: must be at most episode.control_dt (one physics step per control step)"
        )
    if control_steps(tree) < 1:
        raise MtranError(
            f"setting episode.seconds: {tree['episode']['seconds']} s is under one control step "
            f"(episode.control_dt = {tree['episode']['control_dt']} s)"
        )
    steps = tree["episode"]["control_dt"] / tree["physics"]["timestep"]
    if steps > 1000:
        raise MtranError(f"setting physics.timestep: {steps:.3g} physics steps per control step (at most 1000)")
    if abs(steps - round(steps)) > 1e-6:
        raise MtranError(
            "setting physics.timestep: must divide episode.control_dt "
            f"({tree['episode']['control_dt']}) into whole substeps"
        )


def survivors(tree: Settings) -> int:
    """floor(s_rate * population), at least 2 (Table I s_rate)."""
    return max(2, int(tree["ga"]["s_rate"] * tree["ga"]["population"]))


def substeps(tree: Settings) -> int:
    """Physics steps per 15 ms control step."""
    return int(round(tree["episode"]["control_dt"] / tree["physics"]["timestep"]))


def control_steps(tree: Settings) -> int:
    """Control steps per episode (1000 for 15 s at 15 ms)."""
    return int(round(tree["episode"]["seconds"] / tree["episode"]["control_dt"]))
