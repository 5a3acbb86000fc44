"""The cpu backend: MuJoCo C (float64) through ``mujoco.rollout`` on all CPU cores.

One rollout call per 15 ms control step advances the whole population ``n_sub`` physics steps
(each call starts the solver cold: the episode's rule for every backend, see ``episode``); between
calls the CPG of the whole population steps in JAX (``Host``, the same jitted functions the
single-episode simulation uses, so one individual here and in ``simulate.run`` is bitwise the same).
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout

from ..model import episode as E
from ..model.fitness import Metrics
from ..model.genome import Genome
from . import worlds as W
from .host import host, start_state


def usable_cores() -> int:
    """The cores this process may run on (taskset, Slurm), where the OS says; else all of them."""
    if hasattr(os, "sched_getaffinity"):  # Linux
        return len(os.sched_getaffinity(0)) or 1
    return os.cpu_count() or 1


class CpuBackend:
    """``evaluate(genomes) -> Metrics`` for any leading batch shape, on all CPU cores; ``record``."""

    name = "cpu"
    traced = False  # evaluate runs on the host, outside jax.jit

    def __init__(self, mjm: mujoco.MjModel, ep: E.Episode, nthread: int | None = None, models=None):
        """``models``: one MjModel per individual of every batch (same structure, other physical
        parameters: a batch of parameter sets), else ``mjm`` for all."""
        self.mjm, self.ep, self.models = mjm, ep, models
        self.nthread = nthread or usable_cores()
        self.datas = [mujoco.MjData(mjm) for _ in range(self.nthread)]
        self.pool = rollout.Rollout(nthread=self.nthread)
        d, self.state0 = start_state(mjm)
        self.com0 = d.sensordata[ep.com_adr : ep.com_adr + 3].copy()
        t = mujoco.mj_stateSize(mjm, mujoco.mjtState.mjSTATE_TIME)  # the full physics state starts with the time
        self.qpos_sl = slice(t, t + mjm.nq)
        self.qvel_sl = slice(t + mjm.nq, t + mjm.nq + mjm.nv)
        self.cpu = jax.devices("cpu")[0]
        self.host = host(ep)
        self.root = W.root_body(mjm)

    def warmup(self, genomes: Genome) -> None:
        """Compiles the CPG and metric steps for this batch shape (kept out of timings): the
        real code path for two control steps."""
        self.evaluate(genomes, steps=2)

    def close(self):
        self.pool.close()

    def record(self, genome: Genome):
        """(Metrics, Trajectory) of one individual, sampled every control step (MuJoCo C)."""
        from . import simulate

        return simulate.run(self.mjm, self.ep, genome)

    def evaluate(
        self, genomes: Genome, worlds: W.World | None = None, steps: int | None = None, outputs: bool = False
    ) -> Metrics:
        """Metrics of a batch, each genome in its world (``worlds``: the same leading shape; None:
        the nominal world); ``steps`` limits the control steps (warm-up only); with ``outputs``,
        (Metrics, the CPG outputs of every control step (batch, T, num))."""
        with jax.default_device(self.cpu):  # the CPG steps stay beside the CPU physics
            return self._evaluate(genomes, worlds, ep_steps=steps, outputs=outputs)

    def _in_worlds(self, worlds: W.World, lead: tuple):
        """(one MjModel per individual, their start states and start COMs, the worlds flat): one
        model and start state per distinct world of the batch."""
        flat = jax.tree.map(lambda x: np.asarray(x).reshape((-1,) + np.shape(x)[len(lead) :]), worlds)
        n = flat.angles.shape[0]
        rows = np.concatenate([np.asarray(x, np.float64).reshape(n, -1) for x in flat], axis=1)
        _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
        models, states, coms, subtree = [], [], [], W.subtrees(self.mjm)
        for i in first:
            w = W.World(*(x[i] for x in flat))
            models.append(W.mj_model(self.mjm, w, subtree))
            d, state = start_state(models[-1], self.ep.qadr, w.angles)
            states.append(state)
            coms.append(d.sensordata[self.ep.com_adr : self.ep.com_adr + 2].copy())
        inverse = inverse.reshape(-1)
        return [models[k] for k in inverse], np.stack(states)[inverse], np.stack(coms)[inverse], flat

    def _evaluate(
        self, genomes: Genome, worlds: W.World | None = None, ep_steps: int | None = None, outputs: bool = False
    ) -> Metrics:
        ep, h = self.ep, self.host
        m = self.mjm if self.models is None else list(self.models)
        lead = genomes.weights.shape[:-2]
        g = jax.tree.map(lambda x: jnp.asarray(x).reshape((-1,) + x.shape[len(lead) :]), genomes)
        g = jax.device_put(g, self.cpu)
        n = g.weights.shape[0]
        state0, com0, spec, pushes = self.state0[None], self.com0[None, :2], mujoco.mjtState.mjSTATE_CTRL, None
        if worlds is not None:
            m, state0, com0, flat = self._in_worlds(worlds, lead)
            spec |= mujoco.mjtState.mjSTATE_XFRC_APPLIED
            pushes = np.zeros((n, self.mjm.nbody, 6))
        state = np.broadcast_to(state0, (n, self.state0.size)).copy()
        carry = h.start(g)
        path = np.zeros((n, ep.n_ctrl + 1, 2))
        path[:, 0] = com0
        loss = np.zeros(n)
        valid = np.ones(n, bool)
        out_state = np.empty((n, ep.n_sub, state.shape[1]))
        out_sens = np.empty((n, ep.n_sub, self.mjm.nsensordata))
        record = np.zeros((n, ep.n_ctrl, ep.num), np.float32) if outputs else None
        qadr = self.qpos_sl.start + ep.qadr
        dadr = self.qvel_sl.start + ep.dadr
        for t in range(ep.n_ctrl if ep_steps is None else ep_steps):
            carry, ctrl = h.control(g, carry, state[:, qadr].astype(np.float32), t)
            valid &= np.asarray(carry.valid)
            control = np.asarray(ctrl, np.float64)
            if outputs:
                record[:, t] = control
            if pushes is not None:  # the applied forces of every body, after the controls
                pushes[:, self.root, :3] = W.pushing(flat, t, np)
                control = np.concatenate([control, pushes.reshape(n, -1)], axis=1)
            control = np.repeat(control[:, None, :], ep.n_sub, axis=1)
            self.pool.rollout(
                m, self.datas, state, control, control_spec=spec, nstep=ep.n_sub, state=out_state, sensordata=out_sens
            )
            for k in range(ep.n_sub):  # the loss, step by step in the order simulate.run adds it
                omega = state[:, dadr] if k == 0 else out_state[:, k - 1, dadr]
                loss += E.power(ep, out_sens[:, k], omega, np)
            valid &= E.clock_kept(ep, state[:, 0], out_state[:, -1, 0])  # the state starts with the time
            state = out_state[:, -1].copy()
            com = out_sens[:, -1, ep.com_adr : ep.com_adr + 3]
            valid &= E.within_bounds(ep, state[:, self.qpos_sl], state[:, self.qvel_sl], com, np)
            state[~valid] = np.broadcast_to(state0, state.shape)[~valid]  # a failed one idles at its start state
            path[:, t + 1] = np.where(valid[:, None], com[:, :2], path[:, t])
            carry = carry._replace(valid=jnp.asarray(valid))
        carry = carry._replace(loss=jnp.asarray(loss, jnp.float32), valid=jnp.asarray(valid))
        metrics = h.finish(jnp.asarray(path, jnp.float32), carry)
        metrics = jax.tree.map(lambda x: np.asarray(x).reshape(lead + x.shape[1:]), metrics)
        return (metrics, record.reshape(lead + record.shape[1:])) if outputs else metrics
