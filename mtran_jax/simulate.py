"""One individual on MuJoCo C, sampled every 15 ms: the trajectory used for analysis,
plots, videos and playback sequences. The controller is the shared ``episode.control``;
optional playback mode drives the joints with a position servo through the same motors.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from . import analysis
from . import cpg as C
from . import episode as E
from .fitness import Metrics
from .genome import Genome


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


def run(
    mjm: mujoco.MjModel,
    ep: E.Episode,
    genome: Genome | None = None,
    playback: np.ndarray | None = None,
    push: Callable[[float, mujoco.MjData], None] | None = None,
) -> tuple[Metrics, Trajectory]:
    """Simulates one episode: the CPG of ``genome`` or, with ``playback`` (T, num) target
    angles, the position servo. ``push(t, d)`` may set ``d.xfrc_applied`` each step."""
    d = mujoco.MjData(mjm)
    mujoco.mj_resetDataKeyframe(mjm, d, mjm.key("init").id)
    mujoco.mj_forward(mjm, d)
    com_adr = int(mjm.sensor("com").adr[0])
    step = jax.jit(lambda g, c, a, t: E.control(ep, g, c, a, t))
    law = servo(ep)
    num = ep.num
    if genome is None:
        genome = Genome(jnp.zeros((num, num), jnp.int8), jnp.zeros((num, 4), jnp.float32))
    carry = E.start(ep, genome)
    T = ep.n_ctrl
    rec = {k: np.zeros((T, num)) for k in ("angles", "velocity", "output", "coupling", "torque")}
    qpos, com = np.zeros((T, mjm.nq)), np.zeros((T + 1, 3))
    force = np.zeros(T)
    com[0] = d.sensordata[com_adr : com_adr + 3]
    loss, valid = 0.0, True
    for t in range(T):
        angles = d.qpos[ep.qadr].copy()
        carry, out = step(genome, carry, jnp.asarray(angles, jnp.float32), t)
        feed = jnp.matmul(genome.weights.astype(jnp.float32), carry.cpg[:, 0], precision="highest")
        rec["coupling"][t] = np.asarray(C.coupling(feed, num))  # s1 of eq (3)
        rec["output"][t] = np.asarray(out)
        for _ in range(ep.n_sub):
            if playback is not None:
                d.ctrl[:] = law(playback[min(t, len(playback) - 1)], d.qpos[ep.qadr], d.qvel[ep.dadr])
            else:
                d.ctrl[:] = np.asarray(out)
            if push is not None:
                push(d.time, d)
            omega = d.qvel[ep.dadr].copy()
            mujoco.mj_step(mjm, d)
            loss += float(np.abs(d.actuator_force * omega).sum()) * ep.timestep
        c = d.sensordata[com_adr : com_adr + 3]
        valid = valid and bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())
        valid = valid and bool(c[2] < ep.height_limit and np.linalg.norm(d.qvel[:3]) < ep.speed_limit)
        com[t + 1] = c
        qpos[t] = d.qpos
        rec["angles"][t] = d.qpos[ep.qadr]
        rec["velocity"][t] = d.qvel[ep.dadr]
        rec["torque"][t] = d.actuator_force
        force[t] = _connection_force(mjm, d)
    carry = carry._replace(loss=jnp.float32(loss), valid=jnp.bool_(valid))
    metrics = E.finish(ep, jnp.asarray(com[:, :2], jnp.float32), carry)
    if playback is not None:  # no CPG drives the joints: the frequency of the joint motion instead
        half = rec["angles"][T // 2 :]
        freq = np.mean([analysis.frequency(half[:, j], ep.control_dt) for j in range(num)])
        metrics = metrics._replace(frequency=jnp.float32(freq))
    traj = Trajectory(
        np.arange(1, T + 1) * ep.control_dt,
        qpos,
        rec["angles"],
        rec["velocity"],
        rec["output"],
        rec["coupling"],
        com,
        rec["torque"],
        force,
    )
    return jax.tree.map(np.asarray, metrics), traj
