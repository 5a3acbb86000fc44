import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mtran_jax import settings
from mtran_jax.model import genome
from mtran_jax.model.genome import Genome
from mtran_jax.optim import ga, optimizers


def cfg_for(num=6, **kw):
    cfg = settings.override(settings.defaults(), kw)
    return ga.make_config(cfg, genome.allowed(num)), cfg


def test_undx_children_centred_on_midpoint_with_the_stated_spread():
    n = 24
    r = np.random.default_rng(0)
    p1, p2, p3 = (jnp.asarray(r.normal(0, 1, n), jnp.float32) for _ in range(3))
    keys = jax.random.split(jax.random.PRNGKey(0), 20000)
    kids = jax.vmap(ga.undx, (0, None, None, None, None, None))(keys, p1, p2, p3, 0.5, 0.35)
    mid = (p1 + p2) / 2
    d = p2 - p1
    e = d / jnp.linalg.norm(d)
    dist = jnp.linalg.norm((p3 - p1) - jnp.dot(p3 - p1, e) * e)
    dev = kids - mid
    assert float(jnp.linalg.norm(dev.mean(0))) < 0.05
    along = dev @ e  # xi |d|: std alpha |d|
    assert abs(float(along.std()) - 0.5 * float(jnp.linalg.norm(d))) < 0.03 * float(jnp.linalg.norm(d))
    ortho = dev - along[:, None] * e
    # each orthogonal direction: std beta / sqrt(n) * D; total variance (n - 1) of them
    expect = 0.35 / np.sqrt(n) * float(dist) * np.sqrt(n - 1)
    got = float(jnp.sqrt(jnp.mean(jnp.sum(ortho**2, 1))))
    assert abs(got - expect) < 0.03 * expect


def test_npoint_crossover_takes_every_gene_from_a_parent():
    w1 = jnp.full((6, 6), 1, jnp.int8)
    w2 = jnp.full((6, 6), -1, jnp.int8)
    for s in range(20):
        c = ga.npoint_crossover(jax.random.PRNGKey(s), w1, w2, 2)
        flat = np.asarray(c).reshape(-1)
        assert set(np.unique(flat)) <= {1, -1}
        assert np.count_nonzero(np.diff(flat)) == 2  # exactly N = 2 switches
        assert flat[0] == 1


def test_roulette_picks_in_proportion_to_shifted_fitness():
    f = jnp.array([1.0, 2.0, 3.0, 5.0])
    idx = ga.roulette(jax.random.PRNGKey(0), f, 100000)
    freq = np.bincount(np.asarray(idx), minlength=4) / 100000
    shifted = np.array([0, 1, 2, 4]) + 1e-6 * 5
    np.testing.assert_allclose(freq, shifted / shifted.sum(), atol=0.01)


def test_truncation_keeps_exactly_the_top_fraction_and_the_best_first():
    c, _ = cfg_for(**{"ga.population": 20, "ga.m_rate": 0.0})
    pop = jax.vmap(lambda k: genome.random(k, c.lo, c.hi, c.mask))(jax.random.split(jax.random.PRNGKey(1), 20))
    f = jnp.arange(20.0)[::-1] * 0 + jax.random.permutation(jax.random.PRNGKey(2), 20).astype(jnp.float32)
    nxt = ga.reproduce(jax.random.PRNGKey(3), pop, f, c)
    top = np.argsort(-np.asarray(f))[: c.n_survive]
    assert c.n_survive == 12
    np.testing.assert_array_equal(np.asarray(nxt.init[:12]), np.asarray(pop.init)[top])
    assert nxt.init.shape == pop.init.shape and nxt.weights.dtype == jnp.int8
    lo, hi = np.asarray(c.lo), np.asarray(c.hi)
    assert np.all(np.asarray(nxt.init) >= lo - 1e-6) and np.all(np.asarray(nxt.init) <= hi + 1e-6)
    assert np.all(np.diagonal(np.asarray(nxt.weights), axis1=1, axis2=2) == 0)


def test_mutation_rate_holds_and_the_best_is_never_mutated():
    c, _ = cfg_for(**{"ga.population": 200, "ga.m_rate": 0.25})
    pop = jax.vmap(lambda k: genome.random(k, c.lo, c.hi, c.mask))(jax.random.split(jax.random.PRNGKey(1), 200))
    f = jnp.arange(200.0)
    c0 = c._replace(m_rate=0.0)
    changed, best_changed = [], 0
    for s in range(10):
        a = ga.reproduce(jax.random.PRNGKey(s), pop, f, c)
        b = ga.reproduce(jax.random.PRNGKey(s), pop, f, c0)  # same keys, no mutation
        diff = np.any(np.asarray(a.init != b.init).reshape(200, -1), axis=1)
        changed.append(diff.mean())
        best_changed += int(diff[0])
    assert abs(np.mean(changed) - 0.25) < 0.03 and best_changed == 0


def sphere_fitness(pop: Genome, target: Genome):
    """A cheap synthetic problem: match a target network and initial states."""
    return (
        -jnp.sum((pop.weights != target.weights), axis=(1, 2))
        - jnp.sum((pop.init - target.init) ** 2, axis=(1, 2)) / 16
    )


@pytest.mark.parametrize("name", ["ga", "es", "evosax:SNES", "evosax:DifferentialEvolution"])  # CMA-ES: see results.md
def test_optimizer_solves_a_synthetic_problem_in_9_of_10_seeds(name, two_module):
    morph = two_module[0]
    cfg = settings.override(settings.defaults(), {"ga.population": 60, "es.population": 61, "evosax.population": 62})
    opt = optimizers.make(name, cfg, morph)
    assert opt.population == {"ga": 60, "es": 61}.get(name, 62)  # each optimizer its own population setting
    assert (opt.migrate is None) == (name != "ga")  # only the GA declares the island model
    c, _ = cfg_for(morph.num)
    target = genome.random(jax.random.PRNGKey(99), c.lo, c.hi, c.mask)

    @jax.jit
    def run(key):
        def gen(state, _):
            pop = opt.ask(state)
            f = sphere_fitness(pop, target)
            return opt.tell(state, pop, f), jnp.max(f)

        state, best = jax.lax.scan(gen, opt.init(key), None, length=200)
        first = sphere_fitness(opt.ask(opt.init(key)), target).max()
        return first, best

    solved = 0
    for s in range(10):
        first, best = run(jax.random.PRNGKey(s))
        best = np.asarray(best)
        if name == "ga":
            assert np.all(np.diff(np.maximum.accumulate(best)) >= 0)
            assert np.all(np.diff(best) >= -1e-6)  # elitism: the best never decreases
        solved += int(best.max() >= 0.15 * float(first))  # closed 85% of the gap to the optimum, 0
    assert solved >= 9


def test_symmetric_and_local_networks_stay_constrained(two_module):
    from mtran_jax.model.genome import mirror_tables
    from mtran_jax.robot import morphology

    morph = morphology.load("four_legged")
    cfg = settings.override(settings.defaults(), {"ga.symmetric": True, "ga.population": 12})
    opt = optimizers.make("ga", cfg, morph)
    perm, half = mirror_tables(morph.mirror, morph.num)
    state = opt.init(jax.random.PRNGKey(0))
    for s in range(3):
        state = opt.tell(state, state.population, jax.random.normal(jax.random.PRNGKey(s), (12,)))
    w = np.asarray(state.population.weights)
    assert all((x[perm][:, perm] == x).all() for x in w) and np.abs(w).sum() > 0
    local = optimizers.network_mask(morph, "local")
    cfg = settings.override(settings.defaults(), {"ga.network": "local", "ga.population": 12})
    opt = optimizers.make("ga", cfg, morph)
    state = opt.tell(opt.init(jax.random.PRNGKey(1)), opt.init(jax.random.PRNGKey(1)).population, jnp.arange(12.0))
    assert np.all(np.asarray(state.population.weights)[:, local == 0] == 0)
    assert local[6, 7] == 1 and local[6, 0] == 0  # same module yes; module 3 is not connected to module 0
