"""Choosing each seed's best gait on validation worlds (beyond the paper; off by default).

Under ``fitness.replicas`` K > 1 a genome's fitness is its replica statistic over one generation's
draw of K worlds, and the best so far is the highest of many such noisy scores: it favours a genome
whose draw was lucky (the winner's curse). ``robustness.select`` = N re-judges N candidates per seed
(the best so far and the first distinct members of the optimizer's next population: the GA's
survivors, best first, a few of them mutated) on ``robustness.select_worlds`` validation worlds drawn
from a stream of their own (neither a run's replica worlds nor the robustness record's fresh worlds),
each scored by the run's ``fitness.replica_stat``; the highest becomes the seed's best gait, and its
``fitness`` is that score.
It costs one batch of seeds x N x select_worlds episodes on the run's backend.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from ..model.genome import Genome
from ..settings import Typed
from ..sim import worlds

KEY = 0x5E1EC7  # the validation worlds' own stream


def _key(g: Genome, *at) -> bytes:
    """One genome of a batch as bytes, to tell copies apart."""
    return b"".join(np.asarray(x[at]).tobytes() for x in jax.tree.leaves(g))


def candidates(best: Genome, population: Genome | None, n: int) -> Genome:
    """(runs, n', ...): each run's best so far, then the first distinct members of its population up to
    n in all (a converged population repeats genomes); a run with fewer is padded with its best, which
    wins a tie. n' = 1 where the optimizer keeps no population."""
    best = jax.tree.map(np.asarray, best)
    if population is None or n <= 1:
        return jax.tree.map(lambda b: b[:, None], best)
    pop = jax.tree.map(np.asarray, population)
    picks = []
    for r in range(best.weights.shape[0]):
        seen, pick = {_key(best, r)}, []
        for i in range(pop.weights.shape[1]):
            if len(pick) < n - 1 and _key(pop, r, i) not in seen:
                seen.add(_key(pop, r, i))
                pick.append(i)
        picks.append(pick)
    width = max(len(p) for p in picks)

    def gather(b, p):
        pad = [np.repeat(b[r][None], width - len(pick), 0) for r, pick in enumerate(picks)]
        return np.stack([np.concatenate([b[r][None], p[r][pick], pad[r]]) for r, pick in enumerate(picks)])

    return jax.tree.map(gather, best, pop)


def validation_worlds(t: Typed, seed: int, num: int, nbody: int, n_ctrl: int, mass: float) -> worlds.World:
    """The ``robustness.select_worlds`` validation worlds of one seed (leading axis V; ``mass``: the
    structure's, kg)."""
    r = worlds.ranges(t.perturb, t.episode.control_dt, mass)
    key = jax.random.fold_in(jax.random.PRNGKey(KEY), seed)
    return worlds.draw_many(key, r, t.robustness.select_worlds, num, nbody, n_ctrl)


def scores(backend, cands: Genome, seeds: list[int], t: Typed, mjm, ep) -> np.ndarray:
    """(runs, n'): each candidate's ``fitness.replica_stat`` over its seed's validation worlds."""
    runs, n = cands.weights.shape[:2]
    v = t.robustness.select_worlds
    mass = worlds.structure_mass(mjm)
    w = jax.vmap(lambda s: validation_worlds(t, s, ep.num, mjm.nbody, ep.n_ctrl, mass))(jnp.asarray(seeds, jnp.int32))
    w = jax.tree.map(lambda x: jnp.broadcast_to(x[:, None], (runs, n) + x.shape[1:]), w)  # (runs, n, V, ...)
    g = jax.tree.map(lambda x: jnp.broadcast_to(jnp.asarray(x)[:, :, None], (runs, n, v) + x.shape[2:]), cands)
    m = jax.device_get(backend.evaluate(g, w))
    return np.asarray(worlds.aggregate(m, t.fitness.replica_stat).fitness)


def choose(backend, best: list[dict], population: Genome | None, seeds: list[int], t: Typed, mjm, ep) -> list[dict]:
    """``best`` (the runner's per-seed entries) with each seed's gait replaced by the candidate that
    scores highest on the validation worlds, and a ``selection`` record: what was compared, and how."""
    t0 = time.time()
    stacked = jax.tree.map(lambda *x: np.stack(x), *[b["genome"] for b in best])
    cands = candidates(stacked, population, t.robustness.select)
    s = scores(backend, cands, seeds, t, mjm, ep)
    seconds = round(time.time() - t0, 2)
    out = []
    for r, b in enumerate(best):
        i = int(np.argmax(s[r]))
        rec = {
            "candidates": int(s.shape[1]),
            "worlds": t.robustness.select_worlds,
            "stat": t.fitness.replica_stat,
            "scores": [float(x) for x in s[r]],
            "chosen": i,  # 0: the best so far; i > 0: a member of the last population
            "best_so_far_fitness": b["fitness"],
            "backend": backend.name,
            "seconds": seconds,
        }
        g = jax.tree.map(lambda x, r=r, i=i: np.asarray(x[r, i]), cands)
        out.append(b | {"genome": g, "fitness": float(s[r, i]), "selection": rec})
    return out


def line(rec: dict) -> str:
    """The record in words, for the run's closing lines."""
    which = "the best so far" if rec["chosen"] == 0 else f"candidate {rec['chosen']} (of the last population)"
    return (
        f"{which} of {rec['candidates']} candidates, {rec['stat']} {rec['scores'][rec['chosen']]:.4g} over "
        f"{rec['worlds']} validation worlds (the best so far: {rec['scores'][0]:.4g}; "
        f"{rec['backend']}, {rec['seconds']} s)"
    )
