"""The Fig. 5 fit: on frequencies made by known parameters it finds parameters that reproduce them."""

import numpy as np
import pytest

from mtran_jax import settings
from mtran_jax.analysis import identify
from mtran_jax.errors import MtranError


def test_fit_recovers_a_known_no_load_speed_from_its_frequencies():
    base = settings.override(settings.defaults(), {"episode.seconds": 6.0})
    names = ["no_load_speed"]
    known = np.array([[2.2]])
    targets, _ = identify.measure(known, names, base)
    assert np.all(targets > 0.2)  # every case oscillates
    result = identify.fit(names, base, rounds=(8, 6, 6), targets=targets[0], prior_weight=0.0, phase_weight=0.0)
    i = int(np.argmin(result.losses))
    np.testing.assert_allclose(result.freqs[i], targets[0], rtol=0.05)
    assert abs(result.best[0] - 2.2) / 2.2 < 0.15  # the frequency pins the no-load speed down
    lo, hi = identify.constrained(result)["no_load_speed"]
    assert lo <= result.best[0] <= hi


def test_phase_error_takes_either_direction_of_the_loop_and_penalises_no_rhythm():
    ph = np.full((2, 4, 3), np.nan)
    ph[0, 1, 0], ph[0, 2, 0], ph[0, 3] = 0.1, np.pi, 4 * np.pi / 3  # the other travelling direction
    err = identify.phase_error(ph)
    np.testing.assert_allclose(err[0], [0.0, 0.1, 0.0, 0.0], atol=1e-12)
    assert np.all(err[1, 1:] == np.pi)


def test_joint_friction_is_a_setting_with_a_range():
    assert settings.override(settings.defaults(), {"motor.frictionloss": 0.05})["motor"]["frictionloss"] == 0.05
    with pytest.raises(MtranError, match="motor.frictionloss"):
        settings.override(settings.defaults(), {"motor.frictionloss": -0.1})
