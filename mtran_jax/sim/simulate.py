"""One individual on MuJoCo C, sampled every 15 ms: the trajectory used for analysis, plots, videos
and playback sequences (the cpu backend's ``record``). The episode's rules are those of every
backend (``episode``); optional playback mode drives the joints with a position servo through the
same motors.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from ..model import cpg as C
from ..model import episode as E
from ..model import gait
from ..model.fitness import Metrics
from ..model.genome import Genome
from . import memory
from .host import host, start_state


class Trajectory(NamedTuple):
    time: np.ndarray  # (T,) s, end of each control step
    qpos: np.ndarray  # (T, nq) full state, for video
    angles: np.ndarray  # (T, num) joint angles, rad
    velocity: np.ndarray  # (T, num) joint angular velocities, rad/s
    output: np.ndarray  # (T, num) CPG outputs (motor voltage, eq. 5)
    coupling: np.ndarray  # (T, num) s1 of each CPG (eq. 3)
    com: np.ndarray  # (T + 1, 3) centre of mass, from t = 0
    torque: np.ndarray  # (T, num) motor torque at the last substep, N m
    connection_force: np.ndarray  # (T,) largest force at any connection or loop weld, N


def servo(ep: E.Episode) -> Callable:
    """Position servo through the same motors: u = kp (target - angle) - kd omega."""

    def law(target, angle, omega):
        return np.clip(ep.servo_kp * (target - angle) - ep.servo_kd * omega, -ep.ctrl_limit, ep.ctrl_limit)

    return law


def _connection_force(m: mujoco.MjModel, d: mujoco.MjData) -> float:
    best = 0.0
    for s in range(m.nsensor):
        if m.sensor_type[s] == mujoco.mjtSensor.mjSENS_FORCE:
            a = m.sensor_adr[s]
            best = max(best, float(np.linalg.norm(d.sensordata[a : a + 3])))
    if m.neq:  # loop welds: the constraint force rows of each weld
        rows = d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        if rows.any():
            f = d.efc_force[: d.nefc][rows].reshape(-1, 6)[:, :3]
            best = max(best, float(np.linalg.norm(f, axis=1).max()))
    return best


class _Recording:
    """The per-control-step samples of one episode."""

    def __init__(self, mjm: mujoco.MjModel, ep: E.Episode, com0: np.ndarray):
        T, num = ep.n_ctrl, ep.num
        memory.check_recording(T, 5 * num + mjm.nq + 6, ep.seconds)  # the arrays below
        self.rec = {k: np.zeros((T, num)) for k in ("angles", "velocity", "output", "coupling", "torque")}
        self.qpos, self.com, self.path = np.zeros((T, mjm.nq)), np.zeros((T + 1, 3)), np.zeros((T + 1, 2))
        self.force = np.zeros(T)
        self.com[0], self.path[0] = com0, com0[:2]

    def store(self, t: int, mjm, d, ep: E.Episode, c: np.ndarray, valid: bool) -> None:
        self.com[t + 1] = c
        self.path[t + 1] = c[:2] if valid else self.path[t]  # a failed individual's path stops
        self.qpos[t] = d.qpos
        self.rec["angles"][t] = d.qpos[ep.qadr]
        self.rec["velocity"][t] = d.qvel[ep.dadr]
        self.rec["torque"][t] = d.actuator_force
        self.force[t] = _connection_force(mjm, d)

    def trajectory(self, control_dt: float) -> Trajectory:
        r, T = self.rec, len(self.force)
        return Trajectory(
            np.arange(1, T + 1) * control_dt,
            self.qpos,
            r["angles"],
            r["velocity"],
            r["output"],
            r["coupling"],
            self.com,
            r["torque"],
            self.force,
        )


def _substeps(mjm, d, ep: E.Episode, ctrl: Callable[[], np.ndarray], push, loss: float) -> float:
    """The physics steps of one control step; returns the loss integral so far (eq. 7's loss)."""
    d.qacc_warmstart[:] = 0.0  # each control step starts the solver cold, as on every backend
    for _ in range(ep.n_sub):
        d.ctrl[:] = ctrl()
        if push is not None:
            push(d.time, d)
        omega = d.qvel[ep.dadr].copy()
        mujoco.mj_step(mjm, d)
        loss += E.power(ep, d.sensordata, omega, np)
    return loss


def run(
    mjm: mujoco.MjModel,
    ep: E.Episode,
    genome: Genome | None = None,
    playback: np.ndarray | None = None,
    push: Callable[[float, mujoco.MjData], None] | None = None,
) -> tuple[Metrics, Trajectory]:
    """Simulates one episode under the rules of ``episode`` (those of every backend): the CPG of
    ``genome`` or, with ``playback`` (T, num) target angles, the position servo. ``push(t, d)`` may
    set ``d.xfrc_applied`` each step. Without playback or push, its metrics are bitwise those of the
    cpu backend for the same genome."""
    d, state0 = start_state(mjm)
    h, law, num, cpu = host(ep), servo(ep), ep.num, jax.devices("cpu")[0]
    if genome is None:
        genome = Genome(jnp.zeros((num, num), jnp.int8), jnp.zeros((num, 4), jnp.float32))
    g = jax.tree.map(lambda x: jnp.asarray(x)[None], genome)  # a batch of one, as the cpu backend steps it
    with jax.default_device(cpu):
        carry = h.start(g)
    rec = _Recording(mjm, ep, d.sensordata[ep.com_adr : ep.com_adr + 3])
    loss, valid = 0.0, True
    for t in range(ep.n_ctrl):
        with jax.default_device(cpu):
            carry, out = h.control(g, carry, d.qpos[ep.qadr][None].astype(np.float32), t)
        out = np.asarray(out[0], np.float64)
        valid = valid and bool(carry.valid[0])
        feed = jnp.matmul(genome.weights.astype(jnp.float32), carry.cpg[0, :, 0], precision="highest")
        rec.rec["coupling"][t] = np.asarray(C.coupling(feed, num))  # s1 of eq (3)
        rec.rec["output"][t] = out
        target = None if playback is None else playback[min(t, len(playback) - 1)]
        ctrl = (lambda o=out: o) if target is None else (lambda x=target: law(x, d.qpos[ep.qadr], d.qvel[ep.dadr]))
        before = d.time
        loss = _substeps(mjm, d, ep, ctrl, push, loss)
        c = d.sensordata[ep.com_adr : ep.com_adr + 3].copy()
        valid = valid and bool(E.clock_kept(ep, before, d.time)) and bool(E.within_bounds(ep, d.qpos, d.qvel, c, np))
        rec.store(t, mjm, d, ep, c, valid)
        if not valid:  # a failed individual idles at the start state
            mujoco.mj_setState(mjm, d, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        carry = carry._replace(valid=jnp.asarray([valid]))
    carry = carry._replace(loss=jnp.asarray([loss], jnp.float32), valid=jnp.asarray([valid]))
    with jax.default_device(cpu):
        metrics = jax.tree.map(lambda x: x[0], h.finish(jnp.asarray(rec.path[None], jnp.float32), carry))
    if playback is not None:  # no CPG drives the joints: the frequency of the joint motion instead
        half = rec.rec["angles"][ep.n_ctrl // 2 :]
        freq = np.mean([gait.frequency(half[:, j], ep.control_dt) for j in range(num)])
        metrics = metrics._replace(frequency=jnp.float32(freq))
    return jax.tree.map(np.asarray, metrics), rec.trajectory(ep.control_dt)
