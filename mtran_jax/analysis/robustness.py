"""How robust a gait is (beyond the paper): its fitness is one sample of a chaotic system, so every
result is also judged in ``robustness.worlds`` fresh worlds perturbed within the ``perturb`` ranges
(``worlds.draw``) and by a chaos probe (``robustness.chaos`` copies whose initial CPG states are
scaled by 1 + ``robustness.chaos_scale`` x u, u uniform in [-1, 1]), all in one batch on the run's
own backend beside the gait in its nominal world.

The worlds come from ``PRNGKey(KEY)`` folded with the run's seed, a stream no run draws from (a run's
optimizer and its replica worlds start from ``PRNGKey(seed)``). The chaos scale's default, 1e-6, is
a change of a few float32 steps of the CPG state at any magnitude (float32 resolves about 1.2e-7;
1e-9 is below its rounding, and changes nothing).
"""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from ..model.fitness import WORST
from ..model.genome import Genome
from ..settings import Typed
from ..sim import worlds

KEY = 0x0B57  # the probe's own stream


def batch(
    genomes: Genome, seeds: list[int], t: Typed, nbody: int, n_ctrl: int, mass: float
) -> tuple[Genome, worlds.World]:
    """(genomes, worlds) of shape (runs, 1 + M + C): each run's gait in its nominal world, in M fresh
    worlds, and C chaos copies in the nominal world (``mass``: the structure's, kg)."""
    m, c = t.robustness.worlds, t.robustness.chaos
    num = genomes.weights.shape[-1]
    r = worlds.ranges(t.perturb, t.episode.control_dt, mass)

    def one(g: Genome, seed) -> tuple[Genome, worlds.World]:
        kw, kc = jax.random.split(jax.random.fold_in(jax.random.PRNGKey(KEY), seed))
        drawn = worlds.draw_many(kw, r, m, num, nbody, n_ctrl)
        nominal = jax.tree.map(lambda x: jnp.broadcast_to(x, (1 + c,) + x.shape), worlds.identity(num, nbody))
        w = jax.tree.map(lambda a, b: jnp.concatenate([a[:1], b, a[1:]]), nominal, drawn)
        scale = 1.0 + t.robustness.chaos_scale * jax.random.uniform(kc, (c, 1, 1), jnp.float32, -1.0, 1.0)
        init = jnp.concatenate([jnp.broadcast_to(g.init, (1 + m,) + g.init.shape), g.init * scale])
        copies = jax.tree.map(lambda x: jnp.broadcast_to(x, (1 + m + c,) + x.shape), g)
        return copies._replace(init=init), w

    return jax.vmap(one)(genomes, jnp.asarray(seeds, jnp.int32))


def record(
    fitness: np.ndarray, m: int, c: int, scale: float, backend: str, seconds: float, push: dict | None = None
) -> dict:
    """One gait's record from its 1 + M + C fitness values (a failed episode counts as eq. 7's worst);
    ``push``: the shove its worlds gave the structure (``push_of``)."""
    f = np.asarray(fitness, np.float64)
    nominal, w, chaos = float(f[0]), f[1 : 1 + m], f[1 + m :]
    doc = {"backend": backend, "nominal": nominal, "worlds": m, "seconds": seconds}
    if m:
        median = float(np.median(w))
        doc |= {"median": median, "q10": float(np.quantile(w, 0.1)), "q90": float(np.quantile(w, 0.9))}
        doc |= {"share": median / nominal if nominal > 0 else None, "failed": int(np.sum(w <= WORST))}
        doc |= {"median_interval": median_interval(w)}
        doc |= {"push": push} if push else {}
    if c:
        spread = float(chaos.max() - chaos.min()) if c > 1 else 0.0
        doc["chaos"] = {"draws": c, "scale": scale, "min": float(chaos.min()), "max": float(chaos.max())}
        doc["chaos"]["spread"] = spread / abs(nominal) if nominal else None
    return doc


def median_interval(w: np.ndarray, level: float = 0.95) -> dict | None:
    """Where the median over all worlds of these ranges lies, from M of them: the k-th lowest and k-th
    highest of the M (sorted), k the largest with P(Binomial(M, 1/2) < k) <= (1 - level) / 2, a
    distribution-free interval covering it at least ``level`` of the time (``coverage``: exactly how
    often). None where M is too small for one (M < 6 at 95%)."""
    m, tail = len(w), (1.0 - level) / 2.0

    def below(k: int) -> float:  # P(Binomial(M, 1/2) < k)
        return sum(math.comb(m, i) for i in range(k)) / 2.0**m

    k = max((k for k in range(1, m // 2 + 1) if below(k) <= tail), default=None)
    if k is None:
        return None
    x = np.sort(np.asarray(w, np.float64))
    return {"low": float(x[k - 1]), "high": float(x[m - k]), "coverage": round(1.0 - 2.0 * below(k), 4)}


def judge(backend, genomes: Genome, seeds: list[int], cfg: Typed, mjm, ep) -> list[dict] | None:
    """Each run's robustness record (``genomes``: one best gait per seed), evaluated in one batch of
    runs x (1 + M + C) episodes on ``backend``; None where ``robustness.worlds`` and ``.chaos`` are 0."""
    t = cfg.robustness
    if t.worlds == 0 and t.chaos == 0:
        return None
    t0 = time.time()
    mass = worlds.structure_mass(mjm)
    g, w = batch(genomes, seeds, cfg, mjm.nbody, ep.n_ctrl, mass)
    fit = np.asarray(jax.tree.map(np.asarray, backend.evaluate(g, w)).fitness)
    seconds = round(time.time() - t0, 2)
    push = push_of(cfg, mass)
    return [record(f, t.worlds, t.chaos, t.chaos_scale, backend.name, seconds, push) for f in fit]


def push_of(cfg: Typed, mass: float) -> dict:
    """The push of the worlds as this structure meets it: its force (N), that force over the structure's
    mass (m/s^2: a fixed force outweighs the gait of a light structure) and the mass (kg)."""
    force = worlds.ranges(cfg.perturb, cfg.episode.control_dt, mass).push_force
    return {"force": round(float(force), 4), "accel": round(float(force) / mass, 3), "mass": round(mass, 4)}


def line(rec: dict) -> str:
    """The record in words, for the run's closing lines."""
    parts = []
    if rec.get("worlds"):
        share = "n/a" if rec["share"] is None else f"{100 * rec['share']:.0f}%"
        parts.append(
            f"median over {rec['worlds']} fresh worlds {rec['median']:.4g} ({share} of nominal {rec['nominal']:.4g}"
            f"{_interval_words(rec)}; q10 {rec['q10']:.4g}, {rec['failed']} failed{_push_words(rec.get('push'))})"
        )
    if "chaos" in rec and rec["chaos"]["spread"] is not None:
        parts.append(f"chaos spread {100 * rec['chaos']['spread']:.2g}% over {rec['chaos']['draws']} draws")
    return "; ".join(parts) + f" ({rec['backend']}, {rec['seconds']:g} s)"


def share_interval(rec: dict) -> list | None:
    """The record's interval for the worlds' median as shares of nominal, an end that is a failed world
    as None; None for an older record, too few worlds, or no share to give."""
    iv, nominal = rec.get("median_interval"), rec.get("nominal")
    if not iv or not nominal or nominal <= 0:
        return None
    return [None if v <= WORST else v / nominal for v in (iv["low"], iv["high"])]


def shares_words(shares: list) -> str:
    """``share_interval`` in words ("45-96%", "a failed world to 35%"): how far another draw of as many
    worlds could move the share."""
    low, high = shares
    high_words = "a failed world" if high is None else f"{100 * high:.0f}%"
    return f"a failed world to {high_words}" if low is None else f"{100 * low:.0f}-{high_words}"


def _interval_words(rec: dict) -> str:
    shares = share_interval(rec)
    return f", {100 * rec['median_interval']['coverage']:.0f}% interval {shares_words(shares)}" if shares else ""


def _push_words(push: dict | None) -> str:
    if not push:  # a record without its push (an older one)
        return ""
    if not push["force"]:
        return ", no push"
    return f", a push of {push['force']:.3g} N = {push['accel']:.3g} m/s^2 on {push['mass']:.3g} kg"
