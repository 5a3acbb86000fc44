"""What one episode is, independent of the physics backend. Every backend (cpu, mjx, warp) and the
single-episode simulation follow these rules, so they simulate the same episode:

- start: the 'init' keyframe after one forward pass; the CPG at the genome's initial state;
- each 15 ms control step (``control_step``, the one order every path follows, each path giving its
  ``Physics``): the CPG steps on the measured joint angles and its output is the motor voltage
  (``control``); the solver's warm start is cleared (``mujoco.rollout``, which the cpu backend is
  built on, starts every call cold and hands no warm start back, so all backends do); ``n_sub``
  physics steps follow with the voltage held;
- loss: each physics step adds sum |actuator force * joint velocity| * dt, the force read from the
  ``actuatorfrc`` sensors (the motor law of ``robot.motor``, in the MJCF), the velocity that of the
  step's start (``power``);
- validity (``control``, ``control_step``): finite CPG and body state, COM under the height limit, root
  under the speed limit, and on MuJoCo C no reset (``clock_kept``: MuJoCo C resets a simulation whose
  accelerations go non-finite instead of letting them spread); an individual that fails once stays
  invalid, idles at the start state and scores ``fitness.WORST``;
- metrics (``finish``): eq. (7) over the COM path and the CPG output's zero crossings.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Protocol

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from ..robot.morphology import Morphology
from ..settings import SENSOR_AXES, Typed
from . import cpg, fitness
from .genome import Genome, check_signals


@dataclasses.dataclass(frozen=True, eq=False)
class Episode:
    """Static facts of an episode, computed once on the host."""

    n_ctrl: int  # control steps (1000 for 15 s)
    n_sub: int  # physics steps per control step
    control_dt: float
    timestep: float
    qadr: np.ndarray  # qpos address of each joint, in CPG order
    dadr: np.ndarray  # dof address of each joint, in CPG order
    nominal: np.ndarray  # nominal angles = the posture (eq. 6)
    num: int
    cpg: cpg.CPGParams
    coeffs: tuple[float, float, float]  # eq (7) a, b, c
    heading: str
    count_from: int  # control step from which oscillations are counted (second half)
    height_limit: float
    speed_limit: float
    ctrl_limit: float
    servo_kp: float  # playback position servo, per rad
    servo_kd: float  # per rad/s
    com_adr: int  # sensordata address of the COM (3 values)
    force_adr: int  # sensordata address of the actuator forces (num values, CPG order)
    sense_adr: np.ndarray | None = None  # (num, S) sensordata address of each CPG's body signals; None: none
    sense_gain: np.ndarray | None = None  # (S,) gain of each signal (``sensory.*_gain``)
    unroll: int = 1  # MJX: control steps per loop iteration of the episode scan (speed only)
    unroll_substeps: bool = False  # MJX: the physics substeps of a control step as straight-line code

    @property
    def seconds(self) -> float:
        return self.n_ctrl * self.control_dt


def make_episode(mjm: mujoco.MjModel, morph: Morphology, t: Typed) -> Episode:
    jids = [mjm.joint(n).id for n in morph.joint_names()]
    force_adr = [int(mjm.sensor(f"{n}_force").adr[0]) for n in morph.joint_names()]
    if force_adr != list(range(force_adr[0], force_adr[0] + morph.num)):
        raise ValueError("the actuator force sensors must be consecutive, in CPG order")
    n_ctrl = t.control_steps
    mot, ep, phy = t.motor, t.episode, t.physics
    return Episode(
        n_ctrl=n_ctrl,
        n_sub=t.substeps,
        control_dt=ep.control_dt,
        timestep=phy.timestep,
        qadr=np.array([mjm.jnt_qposadr[j] for j in jids]),
        dadr=np.array([mjm.jnt_dofadr[j] for j in jids]),
        nominal=morph.posture_rad().astype(np.float32),
        num=morph.num,
        cpg=cpg.params_from(t),
        coeffs=(t.fitness.a, t.fitness.b, t.fitness.c),
        heading=ep.heading,
        count_from=n_ctrl // 2,
        height_limit=ep.com_height_limit,
        speed_limit=ep.speed_limit,
        ctrl_limit=mot.ctrl_limit,
        servo_kp=mot.servo_kp,
        servo_kd=mot.servo_kd,
        com_adr=int(mjm.sensor("com").adr[0]),
        force_adr=force_adr[0],
        **_senses(mjm, morph, t),
        unroll=phy.unroll,
        unroll_substeps=phy.unroll_substeps,
    )


def _senses(mjm: mujoco.MjModel, morph: Morphology, t: Typed) -> dict:
    """Where each CPG's body signals are in the sensordata (the MJCF's block sensors) and their gains."""
    inputs = t.sensor_inputs
    if not inputs:
        return {}
    blocks = morph.body_names()
    adr = [[int(mjm.sensor(f"{b}_{i}").adr[0]) + k for i in inputs for k in range(SENSOR_AXES)] for b in blocks]
    gain = [getattr(t.sensory, f"{i}_gain") for i in inputs for _ in range(SENSOR_AXES)]
    return {"sense_adr": np.array(adr), "sense_gain": np.array(gain, np.float32)}


class Sensed(NamedTuple):
    """What the CPGs measure at a control step's start."""

    angles: jax.Array  # (..., num) joint angles, CPG order
    signals: jax.Array | None = None  # (..., num, S) each CPG's block signals; None: the paper's CPG


def sensing(ep: Episode, angles, sensordata, xp=jnp) -> Sensed:
    """The joint angles and, with ``sensory.inputs``, each CPG's block signals from the sensordata."""
    signals = None if ep.sense_adr is None else sensordata[..., ep.sense_adr].astype(xp.float32)
    return Sensed(angles.astype(xp.float32), signals)


class Carry(NamedTuple):
    """Controller state carried across control steps for one individual."""

    cpg: jax.Array  # (num, 4)
    sign: jax.Array  # (num,) sign of the last non-zero CPG output (0 before any)
    crossings: jax.Array  # (num,) sign changes of the output counted so far
    loss: jax.Array  # J so far
    valid: jax.Array  # bool


def start(ep: Episode, genome: Genome) -> Carry:
    state = genome.init.astype(jnp.float32)
    sign = jnp.sign(cpg.output(ep.cpg, state))
    return Carry(state, sign, jnp.zeros(ep.num, jnp.float32), jnp.float32(0.0), jnp.bool_(True))


def crossing(sign: jax.Array, out: jax.Array):
    """(new last non-zero sign, 1 where ``out`` crossed zero): an output that touches zero on its way
    from one sign to the other crosses once; one that touches zero and turns back does not cross."""
    s = jnp.sign(out)
    flip = (s != 0) & (sign != 0) & (s != sign)
    return jnp.where(s != 0, s, sign), flip


def control(ep: Episode, genome: Genome, carry: Carry, sensed: Sensed, t: jax.Array):
    """One 15 ms control step: RK4 of eqs (1)-(4) on the measured angles (and, with sensory inputs, the
    body's signals through the genome's sensor weights), motor voltage (5)."""
    check_signals(genome, 0 if ep.sense_adr is None else ep.sense_adr.shape[-1])  # at trace time: shapes
    extra = None  # a genome without sensor weights feels nothing
    if ep.sense_adr is not None and genome.sensor is not None:
        extra = cpg.body_feedback(jnp.asarray(ep.sense_gain), genome.sensor, sensed.signals)
    angles = sensed.angles.astype(jnp.float32)
    state, out = cpg.step(ep.cpg, carry.cpg, genome.weights, angles, ep.nominal, ep.control_dt, extra)
    sign, flip = crossing(carry.sign, out)
    valid = carry.valid & jnp.all(jnp.isfinite(state))  # a non-finite controller fails like a non-finite body
    carry = carry._replace(cpg=state, sign=sign, crossings=carry.crossings + (flip & (t >= ep.count_from)), valid=valid)
    ctrl = jnp.where(carry.valid, out, 0.0)
    return carry, ctrl


def power(ep: Episode, sensordata, omega, xp=jnp):
    """Loss of one physics step: sum |actuator force * joint velocity| * dt (the integrand of J)."""
    force = sensordata[..., ep.force_adr : ep.force_adr + ep.num]
    return xp.sum(xp.abs(force * omega), axis=-1) * ep.timestep


def within_bounds(ep: Episode, qpos, qvel, com, xp=jnp):
    """Finite, COM below the height limit, root slower than the speed limit (over the last axis)."""
    finite = xp.isfinite(qpos).all(-1) & xp.isfinite(qvel).all(-1) & xp.isfinite(com).all(-1)
    return finite & (com[..., 2] < ep.height_limit) & (xp.linalg.norm(qvel[..., 0:3], axis=-1) < ep.speed_limit)


def clock_kept(ep: Episode, before, after, xp=np):
    """Whether MuJoCo C's clock moved on by one control step (``n_sub`` physics steps) from ``before``
    to ``after``: its check of the accelerations (``mj_checkAcc``) resets a simulation that went
    non-finite, clock included, and goes on from there, so a reset body would otherwise pass as valid."""
    return xp.abs(after - before - ep.n_sub * ep.timestep) < 0.5 * ep.timestep


class Physics(Protocol):
    """What one path's physics gives the control step: its own state (MJX data, MuJoCo C states of a
    batch, one MjData), kept in its own precision, the loss integral of eq. (7) inside it."""

    def sensed(self, state) -> Sensed:
        """What the CPG measures: the joint angles in CPG order and the block signals (``sensing``)."""

    def advance(self, state, ctrl, t):
        """The solver started cold, the world's push, ``n_sub`` physics steps with ``ctrl`` held, the
        loss added step by step (``power``) -> (state, MuJoCo C's clock kept: ``clock_kept``)."""

    def body(self, state):
        """(qpos, qvel, com) at the step's end."""

    def keep(self, state, ctrl, carry, valid, t):
        """What the path records of this step (before the idle reset), or None."""

    def idle(self, state, valid):
        """The individuals no longer valid, back at the start state."""


def control_step(ep: Episode, physics: Physics, genome: Genome, carry: Carry, xy, state, t, step_cpg=None, xp=jnp):
    """One 15 ms control step, in the order of every path (cpu, mjx, warp, the single episode): the CPG on
    the measured angles (eqs. 1-5, ``control``; ``step_cpg`` the same jitted for a batch), the physics
    (``Physics.advance``), validity (once invalid, always: finite, in bounds, MuJoCo C's clock kept), the
    COM path point (held where invalid), the step's record, the idle reset. -> (carry, xy, state, record)."""
    carry, ctrl = (step_cpg or (lambda *a: control(ep, *a)))(genome, carry, physics.sensed(state), t)
    state, clock = physics.advance(state, ctrl, t)
    qpos, qvel, com = physics.body(state)
    valid = xp.asarray(carry.valid) & clock & within_bounds(ep, qpos, qvel, com, xp)
    xy = xp.where(valid[..., None], com[..., :2], xy)
    kept = physics.keep(state, ctrl, carry, valid, t)
    return carry._replace(valid=valid), xy, physics.idle(state, valid), kept


def finish(ep: Episode, path, carry: Carry) -> fitness.Metrics:
    counted = (ep.n_ctrl - ep.count_from) * ep.control_dt
    return fitness.summarize(
        path, carry.loss, carry.crossings, counted, ep.seconds, carry.valid, ep.num, ep.coeffs, ep.heading
    )
