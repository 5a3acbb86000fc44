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
    signals: np.ndarray | None = None  # (T, num, S) each CPG's block signals (sensory inputs), else None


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
        s = ep.sense_adr
        self.signals = None if s is None else np.zeros((T, *s.shape))

    def store(self, t: int, mjm, d, ep: E.Episode, c: np.ndarray) -> None:
        self.com[t + 1] = c
        self.qpos[t] = d.qpos
        self.rec["angles"][t] = d.qpos[ep.qadr]
        self.rec["velocity"][t] = d.qvel[ep.dadr]
        self.rec["torque"][t] = d.actuator_force
        self.force[t] = _connection_force(mjm, d)
        if self.signals is not None:  # what the CPGs feel at the next step's start
            self.signals[t] = d.sensordata[ep.sense_adr]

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
            self.signals,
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


class _One:
    """The control step's physics for one episode on MuJoCo C (``E.Physics``): state = (its MjData, the
    loss so far); the CPG's output drives the motors, or with ``playback`` the position servo does."""

    def __init__(self, mjm, ep: E.Episode, genome: Genome, rec: _Recording, state0, playback, push):
        self.mjm, self.ep, self.genome, self.rec, self.state0 = mjm, ep, genome, rec, state0
        self.playback, self.push, self.law = playback, push, servo(ep)

    def sensed(self, state):
        d = state[0]
        return E.sensing(self.ep, d.qpos[self.ep.qadr][None], d.sensordata[None], np)

    def advance(self, state, ctrl, t):
        (d, loss), ep = state, self.ep
        out = np.asarray(ctrl[0], np.float64)
        target = None if self.playback is None else self.playback[min(t, len(self.playback) - 1)]
        law = self.law
        drive = (lambda: out) if target is None else (lambda: law(target, d.qpos[ep.qadr], d.qvel[ep.dadr]))
        before = d.time
        loss = _substeps(self.mjm, d, ep, drive, self.push, loss)
        return (d, loss), E.clock_kept(ep, before, d.time)

    def body(self, state):
        d = state[0]
        return d.qpos, d.qvel, d.sensordata[self.ep.com_adr : self.ep.com_adr + 3][None].copy()

    def keep(self, state, ctrl, carry, valid, t):
        d, ep = state[0], self.ep
        feed = jnp.matmul(self.genome.weights.astype(jnp.float32), carry.cpg[0, :, 0], precision="highest")
        self.rec.rec["coupling"][t] = np.asarray(C.coupling(feed, ep.num))  # s1 of eq (3)
        self.rec.rec["output"][t] = np.asarray(ctrl[0], np.float64)
        self.rec.store(t, self.mjm, d, ep, d.sensordata[ep.com_adr : ep.com_adr + 3].copy())

    def idle(self, state, valid):
        if not valid[0]:  # a failed individual idles at the start state
            mujoco.mj_setState(self.mjm, state[0], self.state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        return state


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
    h, num, cpu = host(ep), ep.num, jax.devices("cpu")[0]
    if genome is None:
        genome = Genome(jnp.zeros((num, num), jnp.int8), jnp.zeros((num, 4), jnp.float32))
    g = jax.tree.map(lambda x: jnp.asarray(x)[None], genome)  # a batch of one, as the cpu backend steps it
    rec = _Recording(mjm, ep, d.sensordata[ep.com_adr : ep.com_adr + 3])
    physics = _One(mjm, ep, genome, rec, state0, playback, push)
    state = (d, 0.0)
    with jax.default_device(cpu):
        carry = h.start(g)
        for t in range(ep.n_ctrl):
            carry, xy, state, _ = E.control_step(ep, physics, g, carry, rec.path[t][None], state, t, h.control, np)
            rec.path[t + 1] = xy[0]
        carry = carry._replace(loss=jnp.asarray([state[1]], jnp.float32), valid=jnp.asarray(carry.valid))
        metrics = jax.tree.map(lambda x: x[0], h.finish(jnp.asarray(rec.path[None], jnp.float32), carry))
    if playback is not None:  # no CPG drives the joints: the frequency of the joint motion instead
        half = rec.rec["angles"][ep.n_ctrl // 2 :]
        freq = np.mean([gait.frequency(half[:, j], ep.control_dt) for j in range(num)])
        metrics = metrics._replace(frequency=jnp.float32(freq))
    return jax.tree.map(np.asarray, metrics), rec.trajectory(ep.control_dt)
