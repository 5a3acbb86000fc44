import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mtran_jax import settings
from mtran_jax.model import cpg, gait

P = cpg.params_from(settings.defaults())  # Table I


def np_derivative(x, W, f1, p=P):
    """Eqs (1)-(4) and (6) written again in float64 NumPy, independently."""
    num = x.shape[0]
    out = np.zeros_like(x)
    for i in range(num):
        u1, v1, u2, v2 = x[i]
        y1, y2 = max(0.0, u1), max(0.0, u2)
        feed1 = sum(W[i, j] * x[j, 0] for j in range(num))
        feed2 = sum(W[i, j] * x[j, 2] for j in range(num))
        s1 = 2.0 / (1.0 + np.exp(-feed1 / num)) - 1.0
        s2 = 2.0 / (1.0 + np.exp(-feed2 / num)) - 1.0
        out[i, 0] = (-u1 - p.w0 * y2 - p.beta * v1 + p.u_e + f1[i] + p.a * s1) / p.tau
        out[i, 1] = (-v1 + y1) / p.tau_prime
        out[i, 2] = (-u2 - p.w0 * y1 - p.beta * v2 + p.u_e - f1[i] + p.a * s2) / p.tau
        out[i, 3] = (-v2 + y2) / p.tau_prime
    return out


def np_rk4(x, W, f1, dt):
    k1 = np_derivative(x, W, f1)
    k2 = np_derivative(x + dt / 2 * k1, W, f1)
    k3 = np_derivative(x + dt / 2 * k2, W, f1)
    k4 = np_derivative(x + dt * k3, W, f1)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def random_case(seed, num=6):
    r = np.random.default_rng(seed)
    x = np.stack([r.uniform(-8, 8, num), r.uniform(0, 3, num), r.uniform(-8, 8, num), r.uniform(0, 3, num)], 1)
    W = r.integers(-1, 2, (num, num)) * (1 - np.eye(num))
    return x, W, r.normal(0, 2, num)


@pytest.mark.parametrize("seed", range(4))
def test_derivative_and_rk4_match_float64_numpy(seed):
    x, W, f = random_case(seed)
    d = cpg.derivative(P, jnp.asarray(x, jnp.float32), jnp.asarray(W, jnp.float32), jnp.asarray(f, jnp.float32))
    ref = np_derivative(x, W, f)
    assert np.linalg.norm(np.asarray(d) - ref) / np.linalg.norm(ref) < 1e-5
    s = cpg.rk4_step(P, jnp.asarray(x, jnp.float32), jnp.asarray(W, jnp.float32), jnp.asarray(f, jnp.float32), 0.015)
    ref = np_rk4(x, W, f, 0.015)
    assert np.linalg.norm(np.asarray(s) - ref) / np.linalg.norm(ref) < 1e-5
    out = cpg.output(P, jnp.asarray(x))
    assert np.allclose(out, -0.125 * np.maximum(0, x[:, 0]) + 0.125 * np.maximum(0, x[:, 2]))


def test_jit_equals_eager_and_vmap_equals_loop():
    cases = [random_case(s) for s in range(5)]
    X = jnp.asarray(np.stack([c[0] for c in cases]), jnp.float32)
    W = jnp.asarray(np.stack([c[1] for c in cases]), jnp.float32)
    F = jnp.asarray(np.stack([c[2] for c in cases]), jnp.float32)
    step = lambda x, w, f: cpg.rk4_step(P, x, w, f, 0.015)  # noqa: E731
    eager = [step(X[i], W[i], F[i]) for i in range(5)]
    jitted = [jax.jit(step)(X[i], W[i], F[i]) for i in range(5)]
    batched = jax.vmap(step)(X, W, F)
    for i in range(5):
        np.testing.assert_allclose(jitted[i], eager[i], rtol=1e-6, atol=1e-5)
        np.testing.assert_allclose(batched[i], eager[i], rtol=1e-6, atol=1e-5)


def free_run(W, seed, steps=2000):
    r = np.random.default_rng(seed)
    n = W.shape[0]
    x = jnp.asarray(
        np.stack([r.uniform(-8, 8, n), r.uniform(0, 3, n), r.uniform(-8, 8, n), r.uniform(0, 3, n)], 1), jnp.float32
    )
    step = jax.jit(lambda s: cpg.rk4_step(P, s, jnp.asarray(W, jnp.float32), jnp.zeros(n), 0.015))
    outs = []
    for _ in range(steps):
        x = step(x)
        outs.append(np.asarray(cpg.output(P, x)))
    return np.array(outs)


@pytest.mark.parametrize("W", [np.zeros((1, 1)), np.array([[0, 1], [1, 0]]), np.array([[0, -1], [-1, 0]])])
def test_without_physics_lone_cpg_and_pairs_settle_to_a_fixed_point(W):
    """With Table I (w0 = 1 + beta) the bare oscillator latches: no joint feedback, no rhythm."""
    out = free_run(W, seed=3)
    assert np.ptp(out[-300:], axis=0).max() < 1e-4


def test_without_physics_inhibitory_loop_of_three_oscillates_2pi_over_3_apart():
    W = np.zeros((3, 3))
    W[1, 0] = W[2, 1] = W[0, 2] = -1
    out = free_run(W, seed=1)[-600:]
    assert np.ptp(out, axis=0).min() > 0.5
    for i in range(3):
        ph = gait.phase_difference(out[:, i], out[:, (i + 1) % 3], 0.015)
        assert min(abs(ph - 2 * np.pi / 3), abs(ph - 4 * np.pi / 3)) < 0.2


def test_the_defaults_are_table_i():
    """Table I's CPG constants and GA rates, written once (defaults.json), as the paper prints them."""
    assert P == cpg.CPGParams(tau=0.05, tau_prime=0.6, beta=1.5, a=3.0, m1=0.125, m2=0.125, k=8.0, w0=2.5, u_e=8.5)
    ga = settings.defaults().ga
    assert (ga.population, ga.generations, ga.s_rate, ga.m_rate) == (150, 150, 0.6, 0.05)
