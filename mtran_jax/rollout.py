"""The MJX backend: one individual's episode as a ``lax.scan``, the population by ``vmap``.

The model is built and ``mjx.put_model`` called once; ``make_evaluator`` returns a jitted
function of a batch of genomes whose shape fixes the compilation (new genomes of the same
shape never recompile).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from . import episode as E
from .fitness import Metrics
from .genome import Genome


class Trajectory(NamedTuple):
    """One individual sampled every control step (15 ms)."""

    qpos: jax.Array  # (T, nq) full model state, for video and playback
    angles: jax.Array  # (T, num) joint angles, rad
    output: jax.Array  # (T, num) CPG outputs (motor voltage)
    feedback: jax.Array  # (T, num) coupling s1 of each CPG (eq. 3)
    com: jax.Array  # (T, 3) centre of mass
    torque: jax.Array  # (T, num) motor torque at the last substep, N m


def initial_data(mjm: mujoco.MjModel, mx: mjx.Model) -> mjx.Data:
    d = mjx.make_data(mjm)
    d = d.replace(qpos=jnp.asarray(mjm.key("init").qpos, d.qpos.dtype))
    return mjx.forward(mx, d)


def make_episode_fn(mjm: mujoco.MjModel, ep: E.Episode, record: bool = False):
    """episode(genome) -> Metrics (or (Metrics, Trajectory) when ``record``)."""
    mx = mjx.put_model(mjm)
    d0 = initial_data(mjm, mx)
    qadr, dadr = jnp.asarray(ep.qadr), jnp.asarray(ep.dadr)
    com_adr = int(mjm.sensor("com").adr[0])

    def episode(genome: Genome):
        def substep(c, _):
            d, loss = c
            omega = d.qvel[dadr]  # velocity the actuator force is computed from
            d = mjx.step(mx, d)
            return (d, loss + jnp.sum(jnp.abs(d.actuator_force * omega)) * ep.timestep), None

        def control_step(c, t):
            d, carry = c
            carry, ctrl = E.control(ep, genome, carry, d.qpos[qadr], t)
            (d, loss), _ = jax.lax.scan(substep, (d.replace(ctrl=ctrl), carry.loss), None, length=ep.n_sub)
            com = d.sensordata[com_adr : com_adr + 3]
            valid = carry.valid & E.within_bounds(ep, d.qpos, d.qvel, com)
            d = jax.tree.map(lambda x, x0: jnp.where(valid, x, x0), d, d0)  # a failed one idles
            carry = carry._replace(loss=loss, valid=valid)
            ys = com[:2]
            if record:
                s1 = jnp.zeros(ep.num)  # filled below from the CPG state
                ys = (com, Trajectory(d.qpos, d.qpos[qadr], carry.prev_out, s1, com, d.actuator_force))
            return (d, carry), ys

        carry0 = E.start(ep, genome)
        (_, carry), ys = jax.lax.scan(control_step, (d0, carry0), jnp.arange(ep.n_ctrl))
        com0 = d0.sensordata[com_adr : com_adr + 2]
        path = jnp.concatenate([com0[None], (ys[0][:, :2] if record else ys)])
        metrics = E.finish(ep, path, carry)
        return (metrics, ys[1]) if record else metrics

    return episode


def make_evaluator(mjm: mujoco.MjModel, ep: E.Episode):
    """A jitted ``evaluate(genomes) -> Metrics`` over any leading batch shape."""
    single = make_episode_fn(mjm, ep)
    batched = jax.vmap(single)

    @jax.jit
    def evaluate(genomes: Genome) -> Metrics:
        lead = genomes.weights.shape[:-2]
        flat = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[len(lead):]), genomes)
        out = batched(flat)
        return jax.tree.map(lambda x: x.reshape(lead + x.shape[1:]), out)

    return evaluate


def trajectory(mjm: mujoco.MjModel, ep: E.Episode, genome: Genome) -> tuple[Metrics, Trajectory]:
    """Metrics and the 15 ms trajectory of one individual (analysis, playback, video)."""
    fn = jax.jit(make_episode_fn(mjm, ep, record=True))
    metrics, traj = fn(genome)
    return jax.tree.map(np.asarray, metrics), jax.tree.map(np.asarray, traj)
