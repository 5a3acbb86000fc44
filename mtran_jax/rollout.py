"""The MJX backend: one individual's episode as a ``lax.scan``, the population by ``vmap``.

The model is built and ``mjx.put_model`` called once; ``make_evaluator`` returns a jitted
function of a batch of genomes whose shape fixes the compilation (new genomes of the same
shape never recompile).
"""

from __future__ import annotations

import contextlib
import io

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from . import episode as E

with contextlib.redirect_stdout(io.StringIO()):  # mjx prints when optional warp is absent
    from mujoco import mjx
from .fitness import Metrics
from .genome import Genome

_forward = jax.jit(mjx.forward)  # one wrapper: its compiled programs are reused by every evaluator of a process


def initial_data(mjm: mujoco.MjModel, mx: mjx.Model) -> mjx.Data:
    """The episode's start state: the 'init' keyframe after one forward pass.

    Jitted: run eagerly, ``mjx.forward`` dispatches (and compiles) some 900 small programs, 30.6 s (two_module)
    to 44.6 s ((a)) on a 2-core CPU in every process; as one program it compiles in 5.8-15.8 s, once, into
    the persistent cache.
    """
    d = mjx.make_data(mjm, device=jax.local_devices()[0])
    d = d.replace(qpos=jnp.asarray(mjm.key("init").qpos, d.qpos.dtype))
    return _forward(mx, d)


def make_episode_fn(mjm: mujoco.MjModel, ep: E.Episode):
    """episode(genome) -> Metrics of one individual."""
    mx = mjx.put_model(mjm, device=jax.local_devices()[0])  # MJX's default is jax.devices()[0], maybe remote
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
            (d, loss), _ = jax.lax.scan(
                substep, (d.replace(ctrl=ctrl), carry.loss), None, length=ep.n_sub, unroll=ep.unroll_substeps
            )
            com = d.sensordata[com_adr : com_adr + 3]
            valid = carry.valid & E.within_bounds(ep, d.qpos, d.qvel, com)
            d = jax.tree.map(lambda x, x0: jnp.where(valid, x, x0), d, d0)  # a failed one idles
            carry = carry._replace(loss=loss, valid=valid)
            return (d, carry), com[:2]

        carry0 = E.start(ep, genome)
        (_, carry), path = jax.lax.scan(control_step, (d0, carry0), jnp.arange(ep.n_ctrl), unroll=ep.unroll)
        path = jnp.concatenate([d0.sensordata[com_adr : com_adr + 2][None], path])
        return E.finish(ep, path, carry)

    return episode


def make_evaluator(mjm: mujoco.MjModel, ep: E.Episode, devices=None):
    """A jitted ``evaluate(genomes) -> Metrics`` over any leading batch shape.

    With more than one local device the flattened population axis is sharded over a
    ``jax.sharding.Mesh`` of them (``NamedSharding``, axis 'pop'), padded to a multiple of the
    device count; XLA partitions the vmapped episodes and gathers their metrics (a few numbers per
    individual) onto every device, so the reductions that follow do not depend on the layout.
    """
    batched = jax.vmap(make_episode_fn(mjm, ep))
    devices = list(devices or jax.local_devices())
    mesh = Mesh(np.array(devices), ("pop",)) if len(devices) > 1 else None

    @jax.jit
    def evaluate(genomes: Genome) -> Metrics:
        lead = genomes.weights.shape[:-2]
        flat = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[len(lead) :]), genomes)
        n = flat.weights.shape[0]
        if mesh is not None:
            pad = (-n) % len(devices)
            flat = jax.tree.map(lambda x: jnp.concatenate([x, x[:pad]]), flat)
            flat = jax.lax.with_sharding_constraint(flat, NamedSharding(mesh, P("pop")))
        out = batched(flat)
        if mesh is not None:  # metrics whole on every device: the GA's sums then run in one order on any layout
            out = jax.lax.with_sharding_constraint(out, NamedSharding(mesh, P()))
        out = jax.tree.map(lambda x: x[:n], out)
        return jax.tree.map(lambda x: x.reshape(lead + x.shape[1:]), out)

    return evaluate
