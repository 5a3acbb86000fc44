"""The range of every number setting: key -> (test, what the test asks), and the magnitude every number
setting keeps (``settings.validate`` applies both; the rules between settings stay there); and the
seeds a batch of runs may have."""

from __future__ import annotations

import numbers
from typing import Any

from .errors import MtranError

INT32 = 2**31  # integer settings and seeds stay in JAX's int32: |value| < 2^31
MAX_SEEDS = 100_000  # runs in one batch (each writes its own seed_<S>/ folder)

_POSITIVE = (lambda v: v > 0, "must be positive")
_ANY = (lambda v: True, "")  # only the magnitude every number setting has
_NOT_NEGATIVE = (lambda v: v >= 0, "must not be negative")


def _at_least(n: int, why: str = "") -> tuple:
    return (lambda v: v >= n, f"must be at least {n}{why}")


def _unit(lo_open: bool = False, hi_open: bool = False) -> tuple:
    text = f"must be in {'(' if lo_open else '['}0, 1{')' if hi_open else ']'}"
    return (lambda v: (v > 0 if lo_open else v >= 0) and (v < 1 if hi_open else v <= 1), text)


# the range of every numeric setting that has one: key -> (test, what the test asks)
RANGES = {
    "ga.population": _at_least(4),
    "es.population": _at_least(3, " (the mean and one antithetic pair)"),
    "evosax.population": _at_least(2),
    "evosax.std_init": _POSITIVE,
    "robustness.worlds": (lambda v: 0 <= v <= 1024, "must be in [0, 1024] (0: no fresh worlds)"),
    "robustness.chaos": (lambda v: 0 <= v <= 1024, "must be in [0, 1024] (0: no chaos probe)"),
    "robustness.chaos_scale": (lambda v: 0 < v <= 1e-2, "must be in (0, 0.01]"),
    "robustness.select": (lambda v: 0 <= v <= 1024, "must be in [0, 1024] (0: report the best so far)"),
    "robustness.select_worlds": (lambda v: 1 <= v <= 1024, "must be in [1, 1024]"),
    "ga.s_rate": _unit(lo_open=True, hi_open=True),
    "ga.m_rate": _unit(),
    "ga.weight_mutation": _unit(),
    "ga.init_sigma": _NOT_NEGATIVE,
    "ga.crossover_points": _at_least(1),
    "ga.generations": _at_least(1),
    "ga.stop_window": _at_least(2),
    "ga.stop_tolerance": _NOT_NEGATIVE,
    "physics.timestep": _POSITIVE,
    "episode.seconds": _POSITIVE,
    "episode.control_dt": _POSITIVE,
    "cpg.tau": _POSITIVE,
    "cpg.tau_prime": _POSITIVE,
    "motor.no_load_speed": _POSITIVE,
    "motor.armature": _NOT_NEGATIVE,
    "motor.stall_torque": _POSITIVE,
    "motor.ctrl_limit": _POSITIVE,
    "motor.servo_kp": _NOT_NEGATIVE,
    "motor.servo_kd": _NOT_NEGATIVE,
    "motor.damping": _NOT_NEGATIVE,
    "motor.frictionloss": _NOT_NEGATIVE,
    "module.pitch": _POSITIVE,
    "module.mass_active": _POSITIVE,
    "module.mass_passive": _POSITIVE,
    "module.mass_link": _POSITIVE,
    "physics.friction": _NOT_NEGATIVE,
    "physics.terrain_seed": _NOT_NEGATIVE,
    "physics.iterations": _at_least(1),
    "physics.ls_iterations": _at_least(1),
    "physics.unroll": _at_least(1),
    "physics.contacts": (lambda v: v >= 0, "must not be negative (0: from the structure)"),
    "physics.rows": (lambda v: v >= 0, "must not be negative (0: from the structure)"),
    "episode.com_height_limit": _POSITIVE,
    "episode.speed_limit": _POSITIVE,
    "es.sigma": _POSITIVE,
    "es.learning_rate": _POSITIVE,
    "undx.alpha": _NOT_NEGATIVE,
    "undx.beta": _NOT_NEGATIVE,
    "run.keep_checkpoints": _at_least(1, " (a run resumes from one)"),
    "run.runs": _at_least(1),
    "run.checkpoint_every": _at_least(1),
    "run.devices": (lambda v: v >= 0, "must not be negative (0: all local devices)"),
    "island.interval": (lambda v: v >= 0, "must not be negative (0: no migration)"),
    "island.migrants": _NOT_NEGATIVE,
    "fitness.replicas": (lambda v: 1 <= v <= 1024, "must be in [1, 1024] (1: one unperturbed episode)"),
    "perturb.joint_deg": (lambda v: 0 <= v <= 45, "must be in [0, 45] degrees"),
    "perturb.friction": _unit(hi_open=True),
    "perturb.mass": _unit(hi_open=True),
    "perturb.stall_torque": _unit(hi_open=True),
    "perturb.no_load_speed": _unit(hi_open=True),
    "perturb.push_force": (lambda v: 0 <= v <= 1000, "must be in [0, 1000] N"),
    "perturb.push_accel": (lambda v: 0 <= v <= 100, "must be in [0, 100] m/s^2 (0: push by perturb.push_force)"),
    "perturb.push_seconds": _NOT_NEGATIVE,
    "cpg.beta": _NOT_NEGATIVE,
    "cpg.a": (lambda v: v >= 0, "must not be negative (the weights give the coupling its sign)"),
    "cpg.m1": _NOT_NEGATIVE,
    "cpg.m2": _NOT_NEGATIVE,
    "cpg.k": _ANY,  # eq. (6)'s gain: a negative one feeds the angle back the other way
    "cpg.w0": _NOT_NEGATIVE,
    "cpg.u_e": _ANY,
    "cpg.u_min": _ANY,  # u_min < u_max, v_min < v_max: ``_relations``
    "cpg.u_max": _ANY,
    "cpg.v_min": _ANY,
    "cpg.v_max": _ANY,
    "module.shrink": _ANY,  # 0 <= shrink < pitch / 4: ``_relations``
    "fitness.a": _ANY,  # eq. (7)'s weights: a user may score another way
    "fitness.b": _ANY,
    "fitness.c": _ANY,
    "es.weight_scale": _NOT_NEGATIVE,
    "run.seed": _ANY,  # |seed| < 2^31 as every integer setting
    "sensory.attitude_gain": _NOT_NEGATIVE,  # the sensor weights give the feedback its sign
    "sensory.gyro_gain": _NOT_NEGATIVE,
}
MAGNITUDE = 1e12  # every number setting: far past any meaningful value, far inside float32 (3e38)


def check_seeds(seeds: Any, where: str = "seeds") -> list[int]:
    """The runs' seeds as a list: integers in int32, distinct, 1 to MAX_SEEDS of them; else one line."""
    if isinstance(seeds, str | bytes) or not hasattr(seeds, "__iter__"):
        raise MtranError(f"{where}: expected a list of integers, got {type(seeds).__name__}")
    seeds = seeds if hasattr(seeds, "__len__") else list(seeds)  # a range(10**10) is counted, never listed
    if not 1 <= len(seeds) <= MAX_SEEDS:
        raise MtranError(f"{where}: {len(seeds):,} seeds; one batch takes 1 to {MAX_SEEDS:,}")
    out: dict[int, None] = {}  # ordered, with a set's lookup
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, numbers.Integral) or not -INT32 <= s < INT32:
            raise MtranError(f"{where}: seed {str(s)[:40]} is not an integer with |value| < 2^31")
        if int(s) in out:
            raise MtranError(f"{where}: seed {s} appears twice (each run needs its own)")
        out[int(s)] = None
    return list(out)
