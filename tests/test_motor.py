"""The motor law has one home (robot/motor.py); the perturbed worlds scale it as the law says (what MuJoCo
applies is checked against the law in test_fitness.py)."""

import numpy as np

from mtran_jax.robot import motor


def test_a_perturbed_motor_is_the_law_of_the_scaled_torque_and_speed():
    ts, w0 = 0.8, 6.0
    gain, bias = motor.actuator(ts, w0)
    gainprm, biasprm = np.zeros(10), np.zeros(10)
    gainprm[motor.GAIN], biasprm[motor.BIAS_VELOCITY] = gain, bias
    g, b = motor.perturbed(gainprm, biasprm, 1.1, 0.9)
    np.testing.assert_allclose([g[motor.GAIN], b[motor.BIAS_VELOCITY]], motor.actuator(ts * 1.1, w0 * 0.9), rtol=1e-12)
    assert np.count_nonzero(g) == 1 and np.count_nonzero(b) == 1  # the other parameters stay 0
