"""The Matsuoka CPG network of the paper (§III-B, eqs. 1-6, Table I). Pure JAX, float32.

State of one CPG: (u1, v1, u2, v2); a network of ``num`` CPGs is an array (num, 4).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..settings import Typed


class CPGParams(NamedTuple):
    """Table I's constants, as the settings give them (their values are written once: defaults.json)."""

    tau: float
    tau_prime: float
    beta: float
    a: float
    m1: float
    m2: float
    k: float
    w0: float
    u_e: float


def params_from(settings: Typed) -> CPGParams:
    """Table I's constants from a settings tree's ``cpg`` namespace."""
    c = settings.cpg
    return CPGParams(**{f: float(getattr(c, f)) for f in CPGParams._fields})


def coupling(feed: jax.Array, num: int) -> jax.Array:
    """s = 2 / (1 + exp(-feed / num)) - 1.  # eqs (3), (4)"""
    return 2.0 / (1.0 + jnp.exp(-feed / num)) - 1.0


def derivative(p: CPGParams, state: jax.Array, weights: jax.Array, f1: jax.Array) -> jax.Array:
    """d(state)/dt for the whole network; ``f1`` is the angle feedback of eq (6)."""
    u1, v1, u2, v2 = state[:, 0], state[:, 1], state[:, 2], state[:, 3]
    num = state.shape[0]
    y1, y2 = jnp.maximum(0.0, u1), jnp.maximum(0.0, u2)
    hi = jax.lax.Precision.HIGHEST  # no TF32 on GPUs: the same sums as on the CPU
    s1 = coupling(jnp.matmul(weights, u1, precision=hi), num)  # eq (3): feed_1i = sum_j weight_ij u_1j
    s2 = coupling(jnp.matmul(weights, u2, precision=hi), num)  # eq (4)
    f2 = -f1  # eq (6)
    du1 = (-u1 - p.w0 * y2 - p.beta * v1 + p.u_e + f1 + p.a * s1) / p.tau  # eq (1)
    dv1 = (-v1 + y1) / p.tau_prime  # eq (1)
    du2 = (-u2 - p.w0 * y1 - p.beta * v2 + p.u_e + f2 + p.a * s2) / p.tau  # eq (2)
    dv2 = (-v2 + y2) / p.tau_prime  # eq (2)
    return jnp.stack([du1, dv1, du2, dv2], axis=1)


def rk4_step(p: CPGParams, state, weights, f1, dt: float):
    """One classical Runge-Kutta step; the feedback is held over the step (§III-B)."""
    k1 = derivative(p, state, weights, f1)
    k2 = derivative(p, state + 0.5 * dt * k1, weights, f1)
    k3 = derivative(p, state + 0.5 * dt * k2, weights, f1)
    k4 = derivative(p, state + dt * k3, weights, f1)
    return state + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def output(p: CPGParams, state: jax.Array) -> jax.Array:
    """Output_i = -m1 y1 + m2 y2, the motor voltage.  # eq (5)"""
    return -p.m1 * jnp.maximum(0.0, state[:, 0]) + p.m2 * jnp.maximum(0.0, state[:, 2])


def feedback(p: CPGParams, angle: jax.Array, nominal: jax.Array) -> jax.Array:
    """f1 = k (angle - nominal_angle).  # eq (6)"""
    return p.k * (angle - nominal)


def body_feedback(gain: jax.Array, sensor: jax.Array, signals: jax.Array) -> jax.Array:
    """Each CPG's feedback from its block (ours, beyond eq. 6): sum_s gain_s sensor_is signal_is, added to f1
    as the angle term is (so f2 = -f1 carries it too)."""
    return jnp.sum(gain * sensor.astype(signals.dtype) * signals, axis=-1)


def step(p: CPGParams, state, weights, angle, nominal, dt: float, extra=None):
    """One 15 ms control step: RK4 with the current joint angles (``extra``: body feedback added to f1);
    returns (state, output)."""
    f1 = feedback(p, angle, nominal)
    f1 = f1 if extra is None else f1 + extra
    state = rk4_step(p, state, weights.astype(state.dtype), f1, dt)
    return state, output(p, state)
