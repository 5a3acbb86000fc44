"""The optimizers behind one interface: ``init(key)``, ``ask(state)``, ``tell(state, pop, fitness)``
per run (vmapped over runs by the loop), and the capabilities an optimizer declares: ``migrate``
(the island model over the runs' axis; None where it has no population to exchange) and ``unbatched``
(a single run may be compiled without the runs axis, its values the same: the GA's).

``ga`` is the paper's GA (§III-D); ``es`` an OpenAI-ES with optax, for comparison; ``evosax:NAME``
any of evosax's strategies (``strategies``). The loop keeps the
best-so-far and applies the stop rule for every optimizer alike.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple, Protocol

import jax
import numpy as np

from ..errors import MtranError
from ..model.genome import Genome, allowed, mirror_tables, signals
from ..robot.morphology import Morphology
from ..settings import Typed
from . import es, ga, strategies

State = Any  # an optimizer's own state: a pytree of arrays (its key included), one per run


class Init(Protocol):
    def __call__(self, key: jax.Array) -> State:
        """A run's first state from its key."""


class Ask(Protocol):
    def __call__(self, state: State) -> Genome:
        """The population to evaluate, (population, ...) genomes."""


class Tell(Protocol):
    def __call__(self, state: State, population: Genome, fitness: jax.Array) -> State:
        """The next state from the population asked and its fitness."""


class Migrate(Protocol):
    def __call__(self, states: State, generation: jax.Array, interval: int, migrants: int) -> State:
        """The states of all runs (leading axis) after the island model's exchange at ``generation``."""


class Optimizer(NamedTuple):
    """An optimizer as pure functions, in the manner of optax's ``GradientTransformation``."""

    name: str
    population: int
    init: Init
    ask: Ask
    tell: Tell
    migrate: Migrate | None = None  # None: no population to exchange (no islands)
    unbatched: bool = False  # one run may drop the runs axis: its values do not depend on it


def network_mask(morph: Morphology, network: str) -> np.ndarray:
    """Which weights may be non-zero: 'global' every pair (§III), 'local' only CPGs of the
    same or of directly connected modules (§V-B). The diagonal is always 0."""
    mask = allowed(morph.num)
    if network == "local":
        near = np.eye(len(morph.modules), dtype=bool)
        for c in morph.connections:
            near[c.active, c.passive] = near[c.passive, c.active] = True
        mask = mask * np.kron(near, np.ones((2, 2), bool)).astype(np.int8)
    return mask


# each module: make_config, init, ask, tell; optionally migrate, SYMMETRIC, SENSORY, UNBATCHED
OPTIMIZERS = {"ga": ga, "es": es}


def check(name: str) -> None:
    """``name`` is an optimizer this installation has (ga, es, evosax:NAME with evosax installed)."""
    if name.startswith(strategies.PREFIX):
        strategies.algorithm(name[len(strategies.PREFIX) :])
    elif name not in OPTIMIZERS:
        raise MtranError(f"optimizer {name!r}: not one of {', '.join(OPTIMIZERS)} or {strategies.PREFIX}NAME")


def make(name: str, cfg: Typed, morph: Morphology) -> Optimizer:
    """The optimizer ``name`` for ``morph`` under ``cfg``; what it cannot do is refused by its capabilities."""
    ga = cfg.ga
    mask = network_mask(morph, ga.network)
    check(name)
    mod, extra = OPTIMIZERS.get(name), {}
    if name.startswith(strategies.PREFIX):
        mod, extra = strategies, {"strategy": name[len(strategies.PREFIX) :]}
    if ga.symmetric:
        if not getattr(mod, "SYMMETRIC", False):
            raise MtranError(f"setting ga.symmetric: the {name} optimizer evolves no symmetric network (§V-A: the GA)")
        if not morph.mirror:
            raise MtranError(f"setting ga.symmetric: configuration {morph.name} has no mirror map")
        extra["mirror"] = mirror_tables(morph.mirror, morph.num)
    if signals(cfg) and not getattr(mod, "SENSORY", False):
        raise MtranError(f"setting sensory.inputs: the {name} optimizer evolves no sensor weights (the GA does)")
    c = mod.make_config(cfg, mask, **extra)
    return Optimizer(
        name,
        c.population,
        functools.partial(mod.init, cfg=c),
        functools.partial(mod.ask, cfg=c),
        functools.partial(mod.tell, cfg=c),
        getattr(mod, "migrate", None),
        getattr(mod, "UNBATCHED", False),
    )
