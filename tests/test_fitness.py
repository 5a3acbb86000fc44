import jax.numpy as jnp
import numpy as np

from mtran_jax.model import fitness


def test_length_and_width_of_a_known_path():
    # out 1 m along x with a 0.2 m bulge in y halfway, then back on the line
    t = np.linspace(0, 1, 101)
    path = np.stack([t, 0.2 * np.sin(np.pi * t)], 1) + [3.0, -1.0]
    length, width = fitness.length_width(jnp.asarray(path))
    assert np.isclose(length, 1.0, atol=1e-6) and np.isclose(width, 0.2, atol=1e-6)
    # rotated 90 degrees: the same numbers
    rot = path @ np.array([[0, 1], [-1, 0]])
    length, width = fitness.length_width(jnp.asarray(rot))
    assert np.isclose(length, 1.0, atol=1e-5) and np.isclose(width, 0.2, atol=1e-5)


def test_width_from_start_when_nearly_no_length():
    path = np.array([[0, 0], [0.05, 0.0], [0.0, 0.03], [0.004, 0.0]])
    length, width = fitness.length_width(jnp.asarray(path))
    assert length < 0.01 and np.isclose(width, 0.05)


def test_fixed_heading_variant():
    path = np.array([[0, 0], [0.5, 0.1], [-0.3, -0.05]])
    length, width = fitness.length_width(jnp.asarray(path), "fixed")
    assert np.isclose(length, -0.3) and np.isclose(width, 0.1)


def test_eq7():
    assert np.isclose(fitness.fitness(1.2, 0.04, 66.9, 18), 200 * 1.2 - 250 * 0.04 - 0.47 * 66.9 / 18)


def test_motor_law_is_what_mujoco_applies(two_module):
    """The MJCF actuator encodes torque = Ts u - (Ts / w0) omega (biastype affine), u clipped, and the
    loss reads that torque from the actuator force sensors."""
    import mujoco

    _, mjm, ep, cfg = two_module
    mot = cfg.motor
    d = mujoco.MjData(mjm)
    r = np.random.default_rng(0)
    for _ in range(5):
        d.qvel[ep.dadr] = r.normal(0, 1.5, ep.num)
        d.ctrl[:] = r.uniform(-1.5, 1.5, ep.num)
        mujoco.mj_forward(mjm, d)
        u = np.clip(d.ctrl, -ep.ctrl_limit, ep.ctrl_limit)
        law = mot.stall_torque * u - (mot.stall_torque / mot.no_load_speed) * d.qvel[ep.dadr]
        np.testing.assert_allclose(d.actuator_force, law, rtol=1e-5, atol=1e-6)
        np.testing.assert_array_equal(d.sensordata[ep.force_adr : ep.force_adr + ep.num], d.actuator_force)


def test_summary_marks_invalid_with_worst():
    path = jnp.zeros((5, 2))
    m = fitness.summarize(path, jnp.float32(1.0), jnp.zeros(4), 1.0, 1.0, jnp.bool_(False), 4, (200, 250, 0.47))
    assert float(m.fitness) == fitness.WORST and not bool(m.valid)
