"""The motor law has one home (robot/motor.py): the MJCF's actuators and the perturbed worlds follow it."""

import mujoco
import numpy as np

from mtran_jax import settings
from mtran_jax.robot import mjcf, morphology, motor


def test_the_mjcf_actuators_exert_the_motor_law():
    cfg = settings.defaults()
    m = mjcf.build_model(morphology.load("two_module"), cfg)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("init").id)
    rng = np.random.default_rng(0)
    d.ctrl[:] = rng.uniform(-0.5, 0.5, m.nu)
    d.qvel[:] = rng.uniform(-2.0, 2.0, m.nv)
    mujoco.mj_forward(m, d)
    omega = d.qvel[m.jnt_dofadr[m.actuator_trnid[:, 0]]]
    law = motor.torque(d.ctrl, omega, cfg["motor"]["stall_torque"], cfg["motor"]["no_load_speed"])
    np.testing.assert_allclose(d.actuator_force, law, rtol=1e-6)


def test_a_perturbed_motor_is_the_law_of_the_scaled_torque_and_speed():
    ts, w0 = 0.8, 6.0
    gain, bias = motor.actuator(ts, w0)
    gainprm, biasprm = np.zeros(10), np.zeros(10)
    gainprm[motor.GAIN], biasprm[motor.BIAS_VELOCITY] = gain, bias
    g, b = motor.perturbed(gainprm, biasprm, 1.1, 0.9)
    np.testing.assert_allclose([g[motor.GAIN], b[motor.BIAS_VELOCITY]], motor.actuator(ts * 1.1, w0 * 0.9), rtol=1e-12)
    assert np.count_nonzero(g) == 1 and np.count_nonzero(b) == 1  # the other parameters stay 0
