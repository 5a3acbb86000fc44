"""The paper's GA (§III-D-3, Table I) in pure JAX: key-first operators written for one
genome and vmapped, static shapes, masks instead of branches.

One generation: sort by fitness; the top ``s_rate`` survive (floor(s_rate * pop), at least
2); the deleted part is refilled by children of roulette-chosen survivors (fitness shifted
to be positive): N-point crossover of the flattened weight matrix, UNDX of the initial
states; then ``m_rate`` of the individuals (never the best) are mutated: initial states
varied narrowly (Gaussian, ``init_sigma`` of each range), a part (``weight_mutation``) of
the weights re-drawn from {-1, 0, 1}.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import MtranError
from ..model import genome as G
from ..model.genome import Genome
from ..settings import Typed


class GAConfig(NamedTuple):
    population: int
    n_survive: int
    m_rate: float
    crossover_points: int
    init_sigma: float
    weight_mutation: float
    alpha: float  # UNDX
    beta: float  # UNDX
    lo: np.ndarray  # (4,) lower bounds of (u1, v1, u2, v2)
    hi: np.ndarray
    mask: np.ndarray  # (num, num) int8: which weights evolve
    mirror: tuple | None = None  # (perm, half) for the symmetric GA of §V-A, else None
    n_signals: int = 0  # body signals per CPG (sensory inputs): the genome's sensor weights evolve too
    sensor_start: str = "random"  # the first generation's sensor weights (``sensory.start``)


class GAState(NamedTuple):
    population: Genome  # (pop, ...) to be evaluated next
    key: jax.Array  # uint32[2]


SYMMETRIC = True  # evolves §V-A's symmetric network (make_config's mirror)
SENSORY = True  # evolves the sensor weights of sensory inputs (the genome's ternary genes)
UNBATCHED = True  # one run's ask and tell give the same values with or without the runs axis


def make_config(t: Typed, mask: np.ndarray, mirror: tuple | None = None) -> GAConfig:
    lo_hi = G.bounds(t)
    ga, num, n_signals = t.ga, mask.shape[0], G.signals(t)
    cuts = num * (num + n_signals) - 1  # N-point crossover cuts the flattened ternary genes between entries
    if ga.crossover_points > cuts:
        raise MtranError(f"setting ga.crossover_points: at most {cuts} for {num} CPGs")
    return GAConfig(
        population=ga.population,
        n_survive=t.survivors,
        m_rate=ga.m_rate,
        crossover_points=ga.crossover_points,
        init_sigma=ga.init_sigma,
        weight_mutation=ga.weight_mutation,
        alpha=t.undx.alpha,
        beta=t.undx.beta,
        lo=lo_hi[0],
        hi=lo_hi[1],
        mask=np.asarray(mask, np.int8),
        mirror=mirror,
        n_signals=n_signals,
        sensor_start=t.sensory.start,
    )


def _constrain(g: Genome, cfg: GAConfig) -> Genome:
    """The symmetric GA keeps every genome mirror-symmetric (§V-A)."""
    if cfg.mirror is None:
        return g
    return g._replace(weights=jax.vmap(lambda w: G.symmetrize(w, *cfg.mirror))(g.weights))


def roulette(key: jax.Array, fitness: jax.Array, n: int) -> jax.Array:
    """n indices drawn with probability proportional to fitness shifted to be positive."""
    shifted = fitness - jnp.min(fitness)
    shifted = shifted + 1e-6 * (jnp.max(shifted) + 1.0)  # the worst keeps a small chance
    return jax.random.choice(key, fitness.shape[0], (n,), p=shifted / jnp.sum(shifted))


def npoint_crossover(key: jax.Array, w1: jax.Array, w2: jax.Array, n_points: int) -> jax.Array:
    """N-point crossover of two flattened weight matrices: segments alternate parents."""
    shape = w1.shape
    a, b = w1.reshape(-1), w2.reshape(-1)
    length = a.shape[0]
    cuts = jax.random.choice(key, jnp.arange(1, length), (n_points,), replace=False)
    seg = jnp.sum(jnp.arange(length)[:, None] >= cuts[None, :], axis=1)  # segment index
    return jnp.where(seg % 2 == 0, a, b).reshape(shape)


def undx(key: jax.Array, p1: jax.Array, p2: jax.Array, p3: jax.Array, alpha: float, beta: float) -> jax.Array:
    """UNDX (Ono & Kobayashi 1997): m + xi d + D sum_k eta_k e_k on flattened vectors.

    m = (p1 + p2) / 2, d = p2 - p1, D = distance of p3 from the line p1-p2, e_k an
    orthonormal basis of the complement of d; xi ~ N(0, alpha^2), eta_k ~ N(0, beta^2/n).
    """
    shape = p1.shape
    x1, x2, x3 = p1.reshape(-1), p2.reshape(-1), p3.reshape(-1)
    n = x1.shape[0]
    k_xi, k_eta = jax.random.split(key)
    d = x2 - x1
    norm = jnp.linalg.norm(d)
    e = jnp.where(norm > 0, d / jnp.maximum(norm, 1e-12), 0.0)
    r3 = x3 - x1
    dist = jnp.linalg.norm(r3 - jnp.dot(r3, e) * e)
    eta = jax.random.normal(k_eta, (n,)) * beta / jnp.sqrt(n)
    eta = eta - jnp.dot(eta, e) * e  # isotropic in the complement of d = sum_k eta_k e_k
    xi = jax.random.normal(k_xi) * alpha
    return ((x1 + x2) / 2 + xi * d + dist * eta).reshape(shape)


def mutate(key: jax.Array, g: Genome, cfg: GAConfig) -> Genome:
    """Narrow Gaussian change of the initial states; re-draw a part of the weights."""
    k_s, k_pick, k_w = jax.random.split(key, 3)
    lo, hi = jnp.asarray(cfg.lo), jnp.asarray(cfg.hi)
    init = g.init + jax.random.normal(k_s, g.init.shape) * cfg.init_sigma * (hi - lo)
    pick = jax.random.bernoulli(k_pick, cfg.weight_mutation, g.weights.shape)
    fresh = jax.random.randint(k_w, g.weights.shape, -1, 2).astype(jnp.int8)
    weights = jnp.where(pick, fresh, g.weights) * jnp.asarray(cfg.mask)
    sensor = g.sensor  # the sensor weights as the weights, from keys of their own (the paper's draws unchanged)
    if sensor is not None:
        k_sp, k_sw = jax.random.split(jax.random.fold_in(key, 3))
        pick = jax.random.bernoulli(k_sp, cfg.weight_mutation, sensor.shape)
        sensor = jnp.where(pick, jax.random.randint(k_sw, sensor.shape, -1, 2).astype(jnp.int8), sensor)
    return Genome(weights.astype(jnp.int8), jnp.clip(init, lo, hi), sensor)


def _crossover(key: jax.Array, p1: Genome, p2: Genome, n_points: int):
    """(weights, sensor) of the children: N-point crossover of the ternary genes, the weight matrix
    flattened and, with sensory inputs, the sensor weights after it (one string, so cuts fall anywhere)."""
    cx = jax.vmap(npoint_crossover, (0, 0, 0, None))
    keys = jax.random.split(key, p1.weights.shape[0])
    if p1.sensor is None:
        return cx(keys, p1.weights, p2.weights, n_points), None
    n, num = p1.weights.shape[0], p1.weights.shape[-1]
    ternary = [jnp.concatenate([p.weights.reshape(n, -1), p.sensor.reshape(n, -1)], axis=1) for p in (p1, p2)]
    child = cx(keys, *ternary, n_points)
    return child[:, : num * num].reshape(p1.weights.shape), child[:, num * num :].reshape(p1.sensor.shape)


def reproduce(key: jax.Array, population: Genome, fitness: jax.Array, cfg: GAConfig) -> Genome:
    """The next population: survivors (best first), children, mutation; the best is kept."""
    k_sel, k_cx, k_undx, k_mut, k_which = jax.random.split(key, 5)
    fitness = jnp.where(jnp.isfinite(fitness), fitness, jnp.min(jnp.where(jnp.isfinite(fitness), fitness, 0.0)) - 1.0)
    order = jnp.argsort(-fitness, stable=True)
    top = order[: cfg.n_survive]
    surv = jax.tree.map(lambda x: x[top], population)
    n_child = cfg.population - cfg.n_survive
    parents = roulette(k_sel, fitness[top], 3 * n_child).reshape(n_child, 3)
    p = [jax.tree.map(lambda x, i=i: x[parents[:, i]], surv) for i in range(3)]
    w, sensor = _crossover(k_cx, p[0], p[1], cfg.crossover_points)
    lo, hi = jnp.asarray(cfg.lo), jnp.asarray(cfg.hi)
    init = jax.vmap(undx, (0, 0, 0, 0, None, None))(
        jax.random.split(k_undx, n_child), p[0].init, p[1].init, p[2].init, cfg.alpha, cfg.beta
    )
    children = Genome((w * jnp.asarray(cfg.mask)).astype(jnp.int8), jnp.clip(init, lo, hi), sensor)
    nxt = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), surv, children)
    mutated = jax.vmap(mutate, (0, 0, None))(jax.random.split(k_mut, cfg.population), nxt, cfg)
    which = jax.random.bernoulli(k_which, cfg.m_rate, (cfg.population,)).at[0].set(False)  # elitism
    out = jax.tree.map(lambda m, x: jnp.where(which.reshape((-1,) + (1,) * (x.ndim - 1)), m, x), mutated, nxt)
    return _constrain(out, cfg)


def init(key: jax.Array, cfg: GAConfig) -> GAState:
    k_pop, k_next = jax.random.split(key)
    pop = jax.vmap(lambda k: G.random(k, cfg.lo, cfg.hi, cfg.mask, cfg.n_signals, cfg.sensor_start))(
        jax.random.split(k_pop, cfg.population)
    )
    return GAState(_constrain(pop, cfg), k_next)


def ask(state: GAState, cfg: GAConfig) -> Genome:
    return state.population


def tell(state: GAState, population: Genome, fitness: jax.Array, cfg: GAConfig) -> GAState:
    key, k_rep = jax.random.split(state.key)
    return GAState(reproduce(k_rep, population, fitness, cfg), key)


def migrate(state: GAState, generation: jax.Array, interval: int, migrants: int) -> GAState:
    """Island model over the runs' leading axis: every ``interval`` generations each run (island)
    replaces its last ``migrants`` individuals by the best ``migrants`` of the previous island (a ring)."""
    pop = state.population  # survivors first, best first
    best = jax.tree.map(lambda x: jnp.roll(x[:, :migrants], 1, axis=0), pop)
    moved = jax.tree.map(lambda x, b: x.at[:, -migrants:].set(b), pop, best)
    now = (generation % interval) == 0
    return state._replace(population=jax.tree.map(lambda a, b: jnp.where(now, a, b), moved, pop))
