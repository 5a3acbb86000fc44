import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mtran_jax.model import fitness, genome
from mtran_jax.sim import backend


@pytest.mark.xdist_group("mjx")  # one worker: the session's MJX programs compile once, Warp's kernels build once
def test_batch_of_8_on_mjx_no_recompile_and_cpu_agrees(two_module, mjx_backend, mjx_evaluate):
    morph, mjm, ep, cfg = two_module
    pop = genome.population(jax.random.PRNGKey(0), 8, morph.num, cfg)
    m = mjx_evaluate(pop)
    assert m.fitness.shape == (8,) and bool(jnp.all(m.valid))
    assert np.isfinite(np.asarray(m.fitness)).all()
    size = mjx_backend.evaluate_with_overflow._cache_size()
    m2 = mjx_evaluate(genome.population(jax.random.PRNGKey(1), 8, morph.num, cfg))
    assert mjx_backend.evaluate_with_overflow._cache_size() == size  # new genomes, same shape: no recompilation
    assert not np.allclose(m.fitness, m2.fitness)
    cpu = backend.make("cpu", mjm, ep)
    c = cpu.evaluate(pop)
    cpu.close()
    # float32 MJX against float64 MuJoCo C, 1 s episodes: same fitness within 5% (+0.5)
    for k in ("fitness", "loss", "length"):
        a, b = np.asarray(getattr(m, k)), np.asarray(getattr(c, k))
        assert np.all(np.abs(a - b) <= 0.05 * np.abs(b) + (0.5 if k == "fitness" else 0.01)), (k, a, b)


@pytest.mark.xdist_group("mjx")  # one worker: the session's MJX programs compile once, Warp's kernels build once
def test_non_finite_individual_is_flagged_and_the_batch_unchanged(two_module, mjx_evaluate):
    morph, mjm, ep, cfg = two_module
    pop = genome.population(jax.random.PRNGKey(0), 8, morph.num, cfg)
    clean = mjx_evaluate(pop)
    bad = pop._replace(init=pop.init.at[3, 0, 0].set(jnp.nan))
    m = mjx_evaluate(bad)
    assert not bool(m.valid[3]) and float(m.fitness[3]) == fitness.WORST
    keep = np.arange(8) != 3
    np.testing.assert_array_equal(np.asarray(m.fitness)[keep], np.asarray(clean.fitness)[keep])
    cpu = backend.make("cpu", mjm, ep)
    c = cpu.evaluate(bad)
    cpu.close()
    assert not bool(c.valid[3]) and float(c.fitness[3]) == fitness.WORST and bool(np.all(c.valid[keep]))


def test_leading_runs_axis(two_module):
    morph, mjm, ep, cfg = two_module
    pop = genome.population(jax.random.PRNGKey(0), 8, morph.num, cfg)
    two = jax.tree.map(lambda x: x.reshape((2, 4) + x.shape[1:]), pop)
    cpu = backend.make("cpu", mjm, ep)
    a, b = cpu.evaluate(two), cpu.evaluate(pop)
    cpu.close()
    assert a.fitness.shape == (2, 4)
    np.testing.assert_array_equal(np.asarray(a.fitness).reshape(-1), np.asarray(b.fitness))
