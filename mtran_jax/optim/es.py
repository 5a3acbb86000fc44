"""An alternative optimizer for comparison: OpenAI-ES on a continuous relaxation of the
genome, with an optax optimizer (Adam) on the search distribution's mean.

Relaxation: real weights w, evaluated as round(clip(w, -1, 1)) in {-1, 0, 1}; initial states
clipped to their ranges. The population is the mean itself (so the best genome tracks the
search distribution's centre) and antithetic Gaussian pairs; centred-rank fitness shaping.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..model.genome import Genome
from ..settings import Typed


class ESConfig(NamedTuple):
    population: int  # 1 + 2k: the mean itself, then k antithetic pairs
    sigma: float
    learning_rate: float
    weight_scale: float  # initial spread of the relaxed weights
    lo: np.ndarray
    hi: np.ndarray
    mask: np.ndarray


class ESState(NamedTuple):
    mean: Genome  # float32 relaxed weights and initial states
    opt: Any  # optax state
    key: jax.Array


def evaluated(population: int) -> int:
    """How many of an ``es.population`` the ES evaluates: its mean and antithetic pairs, 1 + 2k."""
    return 1 + 2 * ((population - 1) // 2)


def make_config(cfg: Typed, mask) -> ESConfig:
    from ..model.genome import bounds

    lo, hi = bounds(cfg)
    es = cfg.es
    return ESConfig(
        evaluated(es.population), es.sigma, es.learning_rate, es.weight_scale, lo, hi, np.asarray(mask, np.int8)
    )


def _optimizer(cfg: ESConfig):
    return optax.adam(cfg.learning_rate)


def _scale(cfg: ESConfig) -> Genome:
    """Per-coordinate scale of the search space: each coordinate's range (weights: the
    relaxed interval [-1.5, 1.5] that rounds to {-1, 0, 1})."""
    num = cfg.mask.shape[0]
    return Genome(jnp.full((num, num), 3.0), jnp.broadcast_to(jnp.asarray(cfg.hi - cfg.lo), (num, 4)))


def _project(mean: Genome, cfg: ESConfig) -> Genome:
    """Keeps the mean where the search is not flat: weights in [-1.5, 1.5], states in range."""
    return Genome(jnp.clip(mean.weights, -1.5, 1.5), jnp.clip(mean.init, jnp.asarray(cfg.lo), jnp.asarray(cfg.hi)))


def decode(mean: Genome, cfg: ESConfig) -> Genome:
    w = jnp.round(jnp.clip(mean.weights, -1.0, 1.0)).astype(jnp.int8) * jnp.asarray(cfg.mask)
    return Genome(w.astype(jnp.int8), jnp.clip(mean.init, jnp.asarray(cfg.lo), jnp.asarray(cfg.hi)))


def init(key: jax.Array, cfg: ESConfig) -> ESState:
    k_w, k_i, key = jax.random.split(key, 3)
    num = cfg.mask.shape[0]
    w = jax.random.normal(k_w, (num, num)) * cfg.weight_scale
    i = jax.random.uniform(k_i, (num, 4), jnp.float32, jnp.asarray(cfg.lo), jnp.asarray(cfg.hi))
    mean = Genome(w, i)
    return ESState(mean, _optimizer(cfg).init(mean), key)


def _noise(key, cfg: ESConfig, mean: Genome) -> Genome:
    half = (cfg.population - 1) // 2
    kw, ki = jax.random.split(key)
    eps = Genome(jax.random.normal(kw, (half,) + mean.weights.shape), jax.random.normal(ki, (half,) + mean.init.shape))
    return jax.tree.map(lambda e: jnp.concatenate([e, -e]), eps)  # antithetic


def ask(state: ESState, cfg: ESConfig) -> Genome:
    eps = _noise(state.key, cfg, state.mean)
    scale = _scale(cfg)
    cand = jax.tree.map(lambda m, e, s: jnp.concatenate([m[None], m + cfg.sigma * s * e]), state.mean, eps, scale)
    return jax.vmap(lambda g: decode(g, cfg))(cand)


def tell(state: ESState, population: Genome, fitness: jax.Array, cfg: ESConfig) -> ESState:
    eps = _noise(state.key, cfg, state.mean)
    f = jnp.where(jnp.isfinite(fitness[1:]), fitness[1:], -jnp.inf)  # the pairs; [0] is the mean
    ranks = jnp.argsort(jnp.argsort(f))
    shaped = ranks / (f.shape[0] - 1) - 0.5  # centred ranks in [-0.5, 0.5]
    grad = jax.tree.map(lambda e: -jnp.tensordot(shaped, e, axes=1) / (f.shape[0] * cfg.sigma), eps)
    updates, opt = _optimizer(cfg).update(grad, state.opt, state.mean)
    updates = jax.tree.map(lambda u, s: u * s, updates, _scale(cfg))  # steps relative to each range
    mean = _project(optax.apply_updates(state.mean, updates), cfg)
    key, _ = jax.random.split(state.key)
    return ESState(mean, opt, key)
