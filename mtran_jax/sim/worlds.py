"""Perturbed worlds for ``fitness.replicas`` (beyond the paper): a genome is scored over K episodes,
each in a world changed within the ``perturb`` ranges, and its fitness is a statistic of the K.

A ``World`` holds multipliers and offsets, the identity world changing nothing:

- ``angles``: initial joint angles, offsets of up to ``perturb.joint_deg`` degrees (the nominal
  angles of eq. 6 stay the posture's: the robot starts a little off the posture it oscillates about);
- ``friction``: the ground's friction, factor 1 ± ``perturb.friction``;
- ``mass``: each body's mass and inertia, factor 1 ± ``perturb.mass``;
- ``stall`` and ``speed``: the motor's stall torque and no-load speed, factors 1 ± the ranges;
- ``push``: one horizontal force across the structure's x axis (the sign drawn), on the root body for
  ``perturb.push_seconds`` from a control step drawn: ``perturb.push_force`` N, or, where
  ``perturb.push_accel`` is set instead, that acceleration times the structure's mass (the same shove
  for a light structure as for a heavy one).

Every draw is uniform within its range. In a generation every individual of a run meets the same K
worlds (common random numbers, so the ranking compares genomes, not worlds), drawn from the run's
optimizer key: a resumed run draws the same worlds. Backends apply a world through model fields the
batch may vary (friction, mass, motor: MJX's jax and warp impls both batch them; the cpu backend
takes one MjModel per world) and through the state (initial angles) and applied forces (push).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from ..model import fitness
from ..model.fitness import Metrics
from ..robot import motor

SALT = 0x5EED  # folds the run's key into a stream apart from the optimizer's own draws


class World(NamedTuple):
    angles: jax.Array  # (num,) rad, added to the initial joint angles
    friction: jax.Array  # () factor on every geom's friction (the ground's is the contact's)
    mass: jax.Array  # (nbody,) factor on each body's mass and inertia
    stall: jax.Array  # () factor on the stall torque
    speed: jax.Array  # () factor on the no-load speed
    push_from: jax.Array  # () int32, first control step of the push
    push_until: jax.Array  # () int32, the control step it ends before
    push: jax.Array  # (3,) N, world frame, on the root body while the push lasts


class Ranges(NamedTuple):
    """The ``perturb`` settings in the units the draw uses."""

    angle: float  # rad
    friction: float
    mass: float
    stall: float
    speed: float
    push_force: float  # N, the mass times perturb.push_accel where that is set
    push_steps: int  # control steps the push lasts


def ranges(t, control_dt: float, mass: float) -> Ranges:
    """From the ``perturb`` settings, for a structure of ``mass`` kg (``structure_mass``)."""
    return Ranges(
        float(np.deg2rad(t.joint_deg)),
        t.friction,
        t.mass,
        t.stall_torque,
        t.no_load_speed,
        t.push_accel * mass if t.push_accel > 0 else t.push_force,  # F = m a
        int(round(t.push_seconds / control_dt)),
    )


def identity(num: int, nbody: int) -> World:
    one = jnp.float32(1.0)
    return World(
        jnp.zeros(num, jnp.float32),
        one,
        jnp.ones(nbody, jnp.float32),
        one,
        one,
        jnp.int32(0),
        jnp.int32(0),
        jnp.zeros(3, jnp.float32),
    )


def draw(key: jax.Array, r: Ranges, num: int, nbody: int, n_ctrl: int) -> World:
    """One world, uniform within the ranges; the push starts at a control step where it ends in time."""
    k = jax.random.split(key, 7)
    u = lambda kk, shape=(): jax.random.uniform(kk, shape, jnp.float32, -1.0, 1.0)  # noqa: E731
    mass = (1.0 + r.mass * u(k[2], (nbody,))).at[0].set(1.0)  # body 0 is the world
    side = jnp.where(jax.random.bernoulli(k[5]), 1.0, -1.0)
    start = jax.random.randint(k[6], (), 0, max(1, n_ctrl - r.push_steps + 1), jnp.int32)
    return World(
        angles=r.angle * u(k[0], (num,)),
        friction=1.0 + r.friction * u(k[1]),
        mass=mass,
        stall=1.0 + r.stall * u(k[3]),
        speed=1.0 + r.speed * u(k[4]),
        push_from=start,
        push_until=start + r.push_steps,
        push=jnp.array([0.0, 1.0, 0.0], jnp.float32) * side * r.push_force,
    )


def draw_many(key: jax.Array, r: Ranges, count: int, num: int, nbody: int, n_ctrl: int) -> World:
    """``count`` worlds (leading axis), one per key split from ``key``: the one draw every stream uses."""
    return jax.vmap(lambda kk: draw(kk, r, num, nbody, n_ctrl))(jax.random.split(key, count))


def for_generation(key: jax.Array, r: Ranges, replicas: int, num: int, nbody: int, n_ctrl: int) -> World:
    """The K worlds of one run's generation (leading axis K), from the run's optimizer key."""
    return draw_many(jax.random.fold_in(key, SALT), r, replicas, num, nbody, n_ctrl)


def pushing(world: World, t, xp=jnp):
    """The push (3,) at control step ``t`` (any leading batch shape)."""
    on = (t >= world.push_from) & (t < world.push_until)
    return xp.where(on[..., None], world.push, 0.0)


FIELDS = ("geom_friction", "body_mass", "body_inertia", "body_subtreemass", "actuator_gainprm", "actuator_biasprm")


def root_body(mjm: mujoco.MjModel) -> int:
    """The body the push acts on: the one of the robot's free joint."""
    return int(mjm.jnt_bodyid[np.flatnonzero(mjm.jnt_type == mujoco.mjtJoint.mjJNT_FREE)[0]])


def structure_mass(mjm: mujoco.MjModel) -> float:
    """The robot's nominal mass, kg: the subtree of its root body."""
    return float(mjm.body_subtreemass[root_body(mjm)])


def subtrees(mjm: mujoco.MjModel) -> np.ndarray:
    """(nbody, nbody) 0/1: row i marks body i and its descendants (a subtree's mass is a row times
    the masses; MuJoCo C and Warp read it from the model, so a world that changes masses sets it)."""
    a = np.eye(mjm.nbody)
    for b in range(mjm.nbody - 1, 0, -1):  # children come after their parents
        a[mjm.body_parentid[b]] += a[b]
    return a


def model_fields(world: World, nominal: dict, subtree: np.ndarray, xp=jnp) -> dict:
    """The model fields of a world from the nominal ones (``FIELDS`` of an MJX Model or an MjModel):
    friction, mass, inertia, subtree masses, and the motor law's gain and bias (``robot.motor``)."""
    mass = nominal["body_mass"] * world.mass
    gain, bias = motor.perturbed(nominal["actuator_gainprm"], nominal["actuator_biasprm"], world.stall, world.speed, xp)
    return {
        "geom_friction": nominal["geom_friction"] * world.friction,
        "body_mass": mass,
        "body_inertia": nominal["body_inertia"] * world.mass[:, None],
        "body_subtreemass": xp.asarray(subtree, mass.dtype) @ mass,
        "actuator_gainprm": gain,
        "actuator_biasprm": bias,
    }


def mj_model(mjm: mujoco.MjModel, world, subtree: np.ndarray) -> mujoco.MjModel:
    """A copy of ``mjm`` in ``world`` (numpy fields), for the cpu backend."""
    m = mjm.__copy__()
    fields = model_fields(jax.tree.map(np.asarray, world), {f: getattr(mjm, f) for f in FIELDS}, subtree, np)
    for f, v in fields.items():
        getattr(m, f)[:] = v
    return m


def quantile_of(stat: str) -> float | None:
    """The quantile a ``fitness.replica_stat`` names (min = 0), None for the mean."""
    return None if stat == "mean" else 0.0 if stat == "min" else int(stat[1:]) / 100.0


def aggregate(m: Metrics, stat: str) -> Metrics:
    """One genome's metrics from its K worlds (last axis). Fitness: the mean (a genome failing in any
    world fails) or a quantile over the K (a failed world counts as the worst fitness; the quantile
    takes one world's value, at position q (K - 1) rounded down). The other metrics: means over the
    worlds that stayed valid."""
    q = quantile_of(stat)
    if q is None:
        valid = jnp.all(m.valid, axis=-1)
        fit = jnp.where(valid, jnp.mean(m.fitness, axis=-1), fitness.WORST)
    else:
        fit = jnp.quantile(m.fitness, q, axis=-1, method="lower")
        valid = fit > fitness.WORST
    w = m.valid.astype(jnp.float32)
    n = jnp.maximum(jnp.sum(w, axis=-1), 1.0)
    mean = lambda x: jnp.where(valid, jnp.sum(jnp.where(m.valid, x, 0.0), axis=-1) / n, jnp.nan)  # noqa: E731
    return Metrics(fit, mean(m.length), mean(m.width), mean(m.loss), mean(m.frequency), mean(m.speed), valid)


class Replicas(NamedTuple):
    """``fitness.replicas`` worlds per genome (K > 1), scored by ``fitness.replica_stat``."""

    count: int
    stat: str
    ranges: Ranges
    num: int
    nbody: int
    n_ctrl: int


def replicas(t, mjm: mujoco.MjModel, ep) -> Replicas | None:
    """The replica plan of a run, None for one unperturbed episode per genome (K = 1)."""
    if t.fitness.replicas == 1:
        return None
    r = ranges(t.perturb, ep.control_dt, structure_mass(mjm))
    return Replicas(t.fitness.replicas, t.fitness.replica_stat, r, ep.num, mjm.nbody, ep.n_ctrl)


def replicate(rep: Replicas, population, keys: jax.Array):
    """(genomes, worlds) of shape (runs, P, K): every genome of a run in each of the run's K worlds
    of this generation (``keys``: the runs' optimizer keys)."""
    worlds = jax.vmap(lambda k: for_generation(k, rep.ranges, rep.count, rep.num, rep.nbody, rep.n_ctrl))(keys)
    runs, p = population.weights.shape[:2]
    genomes = jax.tree.map(lambda x: jnp.repeat(x[:, :, None], rep.count, axis=2), population)
    worlds = jax.tree.map(lambda x: jnp.broadcast_to(x[:, None], (runs, p) + x.shape[1:]), worlds)
    return genomes, worlds
