"""The paper's basic CPG behaviour (§III-C, Fig. 5) with the physics: Cases I-III."""

import jax.numpy as jnp
import numpy as np
import pytest

from mtran_jax import settings
from mtran_jax.model import episode, gait
from mtran_jax.model.genome import Genome
from mtran_jax.robot import mjcf, morphology
from mtran_jax.sim import simulate


def run_case(config, W, seed, seconds=10.0):
    cfg = settings.override(settings.defaults(), {"episode.seconds": seconds})
    morph = morphology.load(config)
    mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
    ep = episode.make_episode(mjm, morph, cfg)
    r = np.random.default_rng(seed)
    n = morph.num
    x0 = np.stack([r.uniform(-8, 8, n), r.uniform(0, 3, n), r.uniform(-8, 8, n), r.uniform(0, 3, n)], 1)
    _, traj = simulate.run(mjm, ep, Genome(jnp.asarray(W, jnp.int8), jnp.asarray(x0, jnp.float32)))
    return traj.output[len(traj.output) // 2 :]


def circ(a, b):
    return abs(np.angle(np.exp(1j * (a - b))))


@pytest.mark.parametrize("seed", [0, 1])
def test_case_I_excitatory_pair_in_phase(seed):
    out = run_case("single", np.array([[0, 1], [1, 0]]), seed)
    assert circ(gait.phase_difference(out[:, 0], out[:, 1], 0.015), 0.0) < 0.2


@pytest.mark.parametrize("seed", [0, 1])
def test_case_II_inhibitory_pair_antiphase(seed):
    out = run_case("single", np.array([[0, -1], [-1, 0]]), seed)
    assert circ(gait.phase_difference(out[:, 0], out[:, 1], 0.015), np.pi) < 0.2


@pytest.mark.parametrize("seed", [0, 1])
def test_case_III_loop_of_three_on_two_modules(seed):
    W = np.zeros((4, 4))
    W[1, 0] = W[2, 1] = W[0, 2] = -1  # 0 -> 1 -> 2 -> 0, CPG 3 uncoupled
    out = run_case("two_module", W, seed)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        ph = gait.phase_difference(out[:, i], out[:, j], 0.015)
        assert min(circ(ph, 2 * np.pi / 3), circ(ph, -2 * np.pi / 3)) < 0.2
