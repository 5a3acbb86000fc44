"""The CPU backend: MuJoCo C through ``mujoco.rollout`` with a persistent thread pool.

One rollout call per 15 ms control step advances the whole population ``n_sub`` physics
steps; between calls the CPG of the whole population is stepped by the same JAX code the
MJX backend uses (``episode.control``), and the same metrics (``episode.finish``) are
computed. Physics is float64 here, float32 in MJX.
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout

from . import episode as E
from .fitness import Metrics
from .genome import Genome


def _usable_cores() -> int:
    """The cores this process may run on (taskset, Slurm), where the OS says; else all of them."""
    if hasattr(os, "sched_getaffinity"):  # Linux
        return len(os.sched_getaffinity(0)) or 1
    return os.cpu_count() or 1


class CpuEvaluator:
    """``evaluate(genomes) -> Metrics`` for any leading batch shape, on all CPU cores."""

    def __init__(self, mjm: mujoco.MjModel, ep: E.Episode, nthread: int | None = None):
        self.mjm, self.ep = mjm, ep
        self.nthread = nthread or _usable_cores()
        self.datas = [mujoco.MjData(mjm) for _ in range(self.nthread)]
        self.pool = rollout.Rollout(nthread=self.nthread)
        d = mujoco.MjData(mjm)
        mujoco.mj_resetDataKeyframe(mjm, d, mjm.key("init").id)
        mujoco.mj_forward(mjm, d)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.state0 = np.zeros(mujoco.mj_stateSize(mjm, spec))
        mujoco.mj_getState(mjm, d, self.state0, spec)
        self.com0 = d.sensordata[mjm.sensor("com").adr[0] : mjm.sensor("com").adr[0] + 3].copy()
        t = mujoco.mj_stateSize(mjm, mujoco.mjtState.mjSTATE_TIME)
        self.qpos_sl = slice(t, t + mjm.nq)
        self.qvel_sl = slice(t + mjm.nq, t + mjm.nq + mjm.nv)
        self.com_sl = slice(int(mjm.sensor("com").adr[0]), int(mjm.sensor("com").adr[0]) + 3)
        self.cpu = jax.devices("cpu")[0]
        self._start = jax.jit(jax.vmap(lambda g: E.start(ep, g)))
        self._control = jax.jit(jax.vmap(lambda g, c, a, t: E.control(ep, g, c, a, t), in_axes=(0, 0, 0, None)))
        self._bounds = jax.jit(jax.vmap(lambda q, v, c: E.within_bounds(ep, q, v, c)))
        self._finish = jax.jit(jax.vmap(lambda p, c: E.finish(ep, p, c)))
        self._torque = jax.jit(lambda c, w: E.motor_torque(ep, c, w))

    def warmup(self, genomes: Genome) -> None:
        """Compiles the CPG and metric steps for this batch shape (kept out of timings): the
        real code path for two control steps."""
        self.evaluate(genomes, steps=2)

    def close(self):
        self.pool.close()

    def evaluate(self, genomes: Genome, steps: int | None = None) -> Metrics:
        """Metrics of a batch; ``steps`` limits the control steps (warm-up only)."""
        with jax.default_device(self.cpu):  # the CPG steps stay beside the CPU physics
            return self._evaluate(genomes, ep_steps=steps)

    def _evaluate(self, genomes: Genome, ep_steps: int | None = None) -> Metrics:
        ep, m = self.ep, self.mjm
        lead = genomes.weights.shape[:-2]
        g = jax.tree.map(lambda x: jnp.asarray(x).reshape((-1,) + x.shape[len(lead) :]), genomes)
        g = jax.device_put(g, self.cpu)
        n = g.weights.shape[0]
        state = np.tile(self.state0, (n, 1))
        carry = self._start(g)
        path = np.zeros((n, ep.n_ctrl + 1, 2))
        path[:, 0] = self.com0[:2]
        loss = np.zeros(n)
        valid = np.ones(n, bool)
        out_state = np.empty((n, ep.n_sub, state.shape[1]))
        out_sens = np.empty((n, ep.n_sub, m.nsensordata))
        qadr = self.qpos_sl.start + ep.qadr
        dadr = self.qvel_sl.start + ep.dadr
        for t in range(ep.n_ctrl if ep_steps is None else ep_steps):
            carry, ctrl = self._control(g, carry, state[:, qadr].astype(np.float32), t)
            ctrl = np.asarray(ctrl, np.float64)
            control = np.repeat(ctrl[:, None, :], ep.n_sub, axis=1)
            self.pool.rollout(m, self.datas, state, control, nstep=ep.n_sub, state=out_state, sensordata=out_sens)
            omega = np.concatenate([state[:, None, dadr], out_state[:, :-1, dadr]], axis=1)
            torque = np.asarray(self._torque(ctrl[:, None, :], omega), np.float64)
            loss += np.abs(torque * omega).sum(axis=(1, 2)) * ep.timestep
            state = out_state[:, -1].copy()
            com = out_sens[:, -1, self.com_sl]
            ok = np.asarray(self._bounds(state[:, self.qpos_sl], state[:, self.qvel_sl], com))
            valid &= ok
            state[~valid] = self.state0  # a failed individual idles at the start state
            path[:, t + 1] = np.where(valid[:, None], com[:, :2], path[:, t])
        carry = carry._replace(loss=np.asarray(loss, np.float32), valid=np.asarray(valid))
        metrics = self._finish(jnp.asarray(path, jnp.float32), carry)
        return jax.tree.map(lambda x: np.asarray(x).reshape(lead + x.shape[1:]), metrics)
