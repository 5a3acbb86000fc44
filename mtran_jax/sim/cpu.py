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
        self.sens0 = d.sensordata.copy()  # the start's sensors: its COM, what the CPGs first feel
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
        """(one MjModel per individual, their start states and start sensordata, the worlds flat): one
        model and start state per distinct world of the batch."""
        flat = jax.tree.map(lambda x: np.asarray(x).reshape((-1,) + np.shape(x)[len(lead) :]), worlds)
        n = flat.angles.shape[0]
        rows = np.concatenate([np.asarray(x, np.float64).reshape(n, -1) for x in flat], axis=1)
        _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
        models, states, sens, subtree = [], [], [], W.subtrees(self.mjm)
        for i in first:
            w = W.World(*(x[i] for x in flat))
            models.append(W.mj_model(self.mjm, w, subtree))
            d, state = start_state(models[-1], self.ep.qadr, w.angles)
            states.append(state)
            sens.append(d.sensordata.copy())
        inverse = inverse.reshape(-1)
        return [models[k] for k in inverse], np.stack(states)[inverse], np.stack(sens)[inverse], flat

    def _evaluate(
        self, genomes: Genome, worlds: W.World | None = None, ep_steps: int | None = None, outputs: bool = False
    ) -> Metrics:
        ep, h = self.ep, self.host
        m = self.mjm if self.models is None else list(self.models)
        lead = genomes.weights.shape[:-2]
        g = jax.tree.map(lambda x: jnp.asarray(x).reshape((-1,) + x.shape[len(lead) :]), genomes)
        g = jax.device_put(g, self.cpu)
        n = g.weights.shape[0]
        state0, sens0, spec, pushes, flat = (
            self.state0[None],
            self.sens0[None],
            mujoco.mjtState.mjSTATE_CTRL,
            None,
            None,
        )
        if worlds is not None:
            m, state0, sens0, flat = self._in_worlds(worlds, lead)
            spec |= mujoco.mjtState.mjSTATE_XFRC_APPLIED
            pushes = np.zeros((n, self.mjm.nbody, 6))
        physics = _Batch(self, m, state0, spec, pushes, flat, n, outputs)
        sens0 = np.broadcast_to(sens0, (n, sens0.shape[1]))
        state = (np.broadcast_to(state0, (n, self.state0.size)).copy(), sens0, np.zeros(n))
        carry = h.start(g)
        path = np.zeros((n, ep.n_ctrl + 1, 2))
        path[:, 0] = sens0[:, ep.com_adr : ep.com_adr + 2]
        record = np.zeros((n, ep.n_ctrl, ep.num), np.float32) if outputs else None
        for t in range(ep.n_ctrl if ep_steps is None else ep_steps):
            carry, path[:, t + 1], state, kept = E.control_step(
                ep, physics, g, carry, path[:, t], state, t, step_cpg=h.control, xp=np
            )
            if outputs:
                record[:, t] = kept
        loss, valid = state[2], np.asarray(carry.valid)
        carry = carry._replace(loss=jnp.asarray(loss, jnp.float32), valid=jnp.asarray(valid))
        metrics = h.finish(jnp.asarray(path, jnp.float32), carry)
        metrics = jax.tree.map(lambda x: np.asarray(x).reshape(lead + x.shape[1:]), metrics)
        return (metrics, record.reshape(lead + record.shape[1:])) if outputs else metrics


class _Batch:
    """The control step's physics for a batch on MuJoCo C (``E.Physics``): state = (full physics states,
    the sensordata of the last physics step, the loss so far in float64); one ``mujoco.rollout`` call per step."""

    def __init__(self, backend: CpuBackend, models, state0, spec, pushes, worlds, n: int, outputs: bool):
        self.b, self.models, self.state0, self.spec, self.pushes, self.worlds = (
            backend,
            models,
            state0,
            spec,
            pushes,
            worlds,
        )
        self.outputs = outputs
        self.out_state = np.empty((n, backend.ep.n_sub, state0.shape[1]))
        self.out_sens = np.empty((n, backend.ep.n_sub, backend.mjm.nsensordata))
        self.qadr = backend.qpos_sl.start + backend.ep.qadr
        self.dadr = backend.qvel_sl.start + backend.ep.dadr

    def sensed(self, state):
        return E.sensing(self.b.ep, state[0][:, self.qadr], state[1], np)

    def advance(self, state, ctrl, t):
        ep, (x, _, loss), n = self.b.ep, state, state[0].shape[0]
        control = np.asarray(ctrl, np.float64)
        if self.pushes is not None:  # the applied forces of every body, after the controls
            self.pushes[:, self.b.root, :3] = W.pushing(self.worlds, t, np)
            control = np.concatenate([control, self.pushes.reshape(n, -1)], axis=1)
        control = np.repeat(control[:, None, :], ep.n_sub, axis=1)  # held over the step (rollout starts cold)
        out_state, out_sens = self.out_state, self.out_sens
        self.b.pool.rollout(
            self.models, self.b.datas, x, control, control_spec=self.spec, nstep=ep.n_sub, state=out_state,
            sensordata=out_sens,
        )  # fmt: skip
        loss = loss.copy()
        for k in range(ep.n_sub):  # the loss, step by step in the order simulate.run adds it
            omega = x[:, self.dadr] if k == 0 else out_state[:, k - 1, self.dadr]
            loss += E.power(ep, out_sens[:, k], omega, np)
        clock = E.clock_kept(ep, x[:, 0], out_state[:, -1, 0])  # the state starts with the time
        return (out_state[:, -1].copy(), out_sens[:, -1].copy(), loss), clock

    def body(self, state):
        com = state[1][:, self.b.ep.com_adr : self.b.ep.com_adr + 3]
        return state[0][:, self.b.qpos_sl], state[0][:, self.b.qvel_sl], com

    def keep(self, state, ctrl, carry, valid, t):
        return np.asarray(ctrl, np.float64) if self.outputs else None

    def idle(self, state, valid):
        x = state[0]
        x[~valid] = np.broadcast_to(self.state0, x.shape)[~valid]  # a failed one idles at its start state
        return x, state[1], state[2]
