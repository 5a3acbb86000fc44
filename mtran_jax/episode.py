"""What one episode is, independent of the physics backend: its static description and the
per-control-step controller (CPG step, crossing count, validity) that both backends share."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from . import cpg, fitness
from .genome import Genome
from .morphology import Morphology
from .settings import Settings, control_steps, substeps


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
    stall_torque: float
    no_load_speed: float
    ctrl_limit: float
    servo_kp: float  # playback position servo, per rad
    servo_kd: float  # per rad/s
    unroll: int = 1  # MJX: control steps per loop iteration of the episode scan (speed only)
    unroll_substeps: bool = False  # MJX: the physics substeps of a control step as straight-line code

    @property
    def seconds(self) -> float:
        return self.n_ctrl * self.control_dt


def make_episode(mjm: mujoco.MjModel, morph: Morphology, cfg: Settings) -> Episode:
    jids = [mjm.joint(n).id for n in morph.joint_names()]
    n_ctrl = control_steps(cfg)
    mot = cfg["motor"]
    return Episode(
        n_ctrl=n_ctrl,
        n_sub=substeps(cfg),
        control_dt=cfg["episode"]["control_dt"],
        timestep=cfg["physics"]["timestep"],
        qadr=np.array([mjm.jnt_qposadr[j] for j in jids]),
        dadr=np.array([mjm.jnt_dofadr[j] for j in jids]),
        nominal=morph.posture_rad().astype(np.float32),
        num=morph.num,
        cpg=cpg.params_from(cfg),
        coeffs=(cfg["fitness"]["a"], cfg["fitness"]["b"], cfg["fitness"]["c"]),
        heading=cfg["episode"]["heading"],
        count_from=n_ctrl // 2,
        height_limit=cfg["episode"]["com_height_limit"],
        speed_limit=cfg["episode"]["speed_limit"],
        stall_torque=mot["stall_torque"],
        no_load_speed=mot["no_load_speed"],
        ctrl_limit=mot["ctrl_limit"],
        servo_kp=mot["servo_kp"],
        servo_kd=mot["servo_kd"],
        unroll=cfg["physics"]["unroll"],
        unroll_substeps=cfg["physics"]["unroll_substeps"],
    )


class Carry(NamedTuple):
    """Controller state carried across control steps for one individual."""

    cpg: jax.Array  # (num, 4)
    prev_out: jax.Array  # (num,) last CPG output
    crossings: jax.Array  # (num,) sign changes of the output counted so far
    loss: jax.Array  # J so far
    valid: jax.Array  # bool


def start(ep: Episode, genome: Genome) -> Carry:
    state = genome.init.astype(jnp.float32)
    return Carry(state, cpg.output(ep.cpg, state), jnp.zeros(ep.num, jnp.float32), jnp.float32(0.0), jnp.bool_(True))


def control(ep: Episode, genome: Genome, carry: Carry, angles: jax.Array, t: jax.Array):
    """One 15 ms control step: RK4 of eqs (1)-(4) on the measured angles, motor voltage (5)."""
    state, out = cpg.step(ep.cpg, carry.cpg, genome.weights, angles.astype(jnp.float32), ep.nominal, ep.control_dt)
    flips = (jnp.sign(out) != jnp.sign(carry.prev_out)) & (t >= ep.count_from)
    carry = carry._replace(cpg=state, prev_out=out, crossings=carry.crossings + flips)
    ctrl = jnp.where(carry.valid, out, 0.0)
    return carry, ctrl


def motor_torque(ep: Episode, ctrl, omega):
    """DC motor law: torque = Ts u - (Ts / w0) omega, u clipped to the ctrlrange (Table III)."""
    u = jnp.clip(ctrl, -ep.ctrl_limit, ep.ctrl_limit)
    return ep.stall_torque * u - (ep.stall_torque / ep.no_load_speed) * omega


def within_bounds(ep: Episode, qpos, qvel, com):
    """Finite, COM below the height limit, root slower than the speed limit."""
    finite = jnp.all(jnp.isfinite(qpos)) & jnp.all(jnp.isfinite(qvel)) & jnp.all(jnp.isfinite(com))
    return finite & (com[2] < ep.height_limit) & (jnp.linalg.norm(qvel[0:3]) < ep.speed_limit)


def finish(ep: Episode, path, carry: Carry) -> fitness.Metrics:
    counted = (ep.n_ctrl - ep.count_from) * ep.control_dt
    return fitness.summarize(
        path, carry.loss, carry.crossings, counted, ep.seconds, carry.valid, ep.num, ep.coeffs, ep.heading
    )
