"""evosax's evolution strategies behind the project's optimizer protocol (``--optimizer evosax:NAME``;
the ``evosax`` extra): CMA-ES, SNES, PGPE, OpenAI-ES, xNES, DE, PSO and the rest, each on a continuous
encoding of the whole genome.

Encoding (ours; the paper has only the GA): one real gene per weight that may be non-zero (the
network mask: no self-connection, §V-B's local rule where set) and one per initial CPG state. A
weight is ``clip(round(z), -1, 1)`` (thresholds at ±0.5, so a unit step of the search moves it by
one level), an initial state ``lo + (hi - lo) * clip(z, 0, 1)`` (its range mapped to [0, 1]). Every
gene thus has a scale of about one, which the strategies' isotropic starts assume. The start: a
mean drawn like the GA's random genomes (weight genes uniform in [-1, 1], state genes in [0, 1]),
``evosax.std_init`` where the strategy has that parameter (else evosax's default). A
population-based strategy (DE, PSO, the GAs) starts from such random genomes, unevaluated (taken as
the worst). evosax minimises: it is told ``-fitness``, an invalid individual's fitness as the worst.
The state carries the run's key (``key``: the loop draws replica worlds from it, as for the GA)."""

from __future__ import annotations

import difflib
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import MtranError
from ..model.genome import Genome, bounds
from ..settings import Typed

PREFIX = "evosax:"


class StrategyConfig(NamedTuple):
    population: int
    strategy: Any  # the evosax algorithm object (hashable by identity)
    params: Any  # its parameters
    pop_based: bool
    index: np.ndarray  # the flat indices of the evolved weights
    num: int
    lo: np.ndarray
    hi: np.ndarray


class StrategyState(NamedTuple):
    inner: Any  # evosax's state
    key: jax.Array


def names() -> list[str]:
    """Every strategy evosax offers (none without the extra)."""
    try:
        import evosax.algorithms as A
    except ImportError:
        return []
    return sorted({**A.distribution_based_algorithms, **A.population_based_algorithms})


def algorithm(name: str):
    """(the evosax class, whether it is population-based); one line where evosax or the name is missing."""
    try:
        import evosax.algorithms as A
    except ImportError:
        raise MtranError(f'--optimizer {PREFIX}{name} needs evosax: pip install -e ".[evosax]"') from None
    known = {**A.distribution_based_algorithms, **A.population_based_algorithms}
    if name not in known:
        close = difflib.get_close_matches(name, known, 1, 0.6)
        hint = f"did you mean {PREFIX}{close[0]}? " if close else ""
        known_list = ", ".join(sorted(known))
        raise MtranError(f"--optimizer {PREFIX}{name}: not an evosax strategy ({hint}known: {known_list})")
    return known[name], name in A.population_based_algorithms


def make_config(cfg: Typed, mask, strategy: str) -> StrategyConfig:
    cls, pop_based = algorithm(strategy)
    t = cfg.evosax
    index = np.flatnonzero(np.asarray(mask))
    num = np.asarray(mask).shape[0]
    dim = index.size + 4 * num
    try:
        algo = cls(population_size=t.population, solution=jnp.zeros(dim, jnp.float32))
        params = algo.default_params
    except TypeError as e:  # a strategy that needs more than a population and a solution shape
        raise MtranError(f"--optimizer {PREFIX}{strategy}: needs arguments this tool does not give ({e})") from None
    if "std_init" in getattr(params, "__dataclass_fields__", {}):
        params = params.replace(std_init=t.std_init)
    lo, hi = bounds(cfg)
    return StrategyConfig(t.population, algo, params, pop_based, index, num, lo, hi)


def decode(z: jax.Array, cfg: StrategyConfig) -> Genome:
    """One genome from its genes (the encoding above)."""
    n = cfg.index.size
    w = jnp.zeros(cfg.num * cfg.num, jnp.int8).at[cfg.index].set(jnp.clip(jnp.round(z[:n]), -1, 1).astype(jnp.int8))
    states = jnp.asarray(cfg.lo) + jnp.asarray(cfg.hi - cfg.lo) * jnp.clip(z[n:].reshape(cfg.num, 4), 0.0, 1.0)
    return Genome(w.reshape(cfg.num, cfg.num), states.astype(jnp.float32))


def _random_genes(key, cfg: StrategyConfig, shape=()) -> jax.Array:
    kw, ks = jax.random.split(key)
    w = jax.random.uniform(kw, shape + (cfg.index.size,), jnp.float32, -1.0, 1.0)
    s = jax.random.uniform(ks, shape + (4 * cfg.num,), jnp.float32)
    return jnp.concatenate([w, s], axis=-1)


def init(key: jax.Array, cfg: StrategyConfig) -> StrategyState:
    k_start, k_init, key = jax.random.split(key, 3)
    algo = cfg.strategy
    if cfg.pop_based:
        genes = _random_genes(k_start, cfg, (cfg.population,))
        inner = algo.init(k_init, genes, jnp.full((cfg.population,), jnp.inf), cfg.params)
    else:
        inner = algo.init(k_init, _random_genes(k_start, cfg), cfg.params)
    return StrategyState(inner, key)


def _asked(state: StrategyState, cfg: StrategyConfig):
    k_ask, k_tell, key = jax.random.split(state.key, 3)
    genes, inner = cfg.strategy.ask(k_ask, state.inner, cfg.params)
    return genes, inner, k_tell, key


def ask(state: StrategyState, cfg: StrategyConfig) -> Genome:
    genes, *_ = _asked(state, cfg)
    return jax.vmap(lambda z: decode(z, cfg))(genes)


def tell(state: StrategyState, population: Genome, fitness: jax.Array, cfg: StrategyConfig) -> StrategyState:
    from ..model.fitness import WORST

    genes, inner, k_tell, key = _asked(state, cfg)  # the same draw as ``ask``: the genes behind ``population``
    loss = -jnp.where(jnp.isfinite(fitness), fitness, WORST)
    inner, _ = cfg.strategy.tell(k_tell, genes, loss, inner, cfg.params)
    return StrategyState(inner, key)
