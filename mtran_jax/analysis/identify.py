"""Identify the unknown joint physics on the paper's basic CPG experiments (Fig. 5, §III-C), which
involve no evolution: four fixed CPG networks whose rhythm comes from the joint feedback through the
motor. A batch of parameter sets runs as one cpu-backend batch (one MjModel per individual); the fit
minimises the frequencies' relative error plus the phases' error, with a prior that keeps each
parameter near its reference value (Table III and our defaults).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .. import settings
from ..model import episode, gait
from ..model.genome import Genome
from ..robot import mjcf, morphology

# the paper's four cases: frequency (Hz) and phase difference (rad; None: one CPG)
PAPER = {
    "stand-alone": (0.55, None),
    "Case I": (0.88, 0.0),
    "Case II": (0.95, np.pi),
    "Case III": (1.25, 2 * np.pi / 3),
}


class Case(NamedTuple):
    label: str
    config: str
    weights: np.ndarray
    used: list[int]  # the CPGs whose outputs are compared (frequency of the first, phases of neighbours)


def cases() -> list[Case]:
    w3 = np.zeros((4, 4))
    w3[1, 0] = w3[2, 1] = w3[0, 2] = -1
    return [
        Case("stand-alone", "single", np.zeros((2, 2)), [0]),
        Case("Case I", "single", np.array([[0, 1], [1, 0]]), [0, 1]),
        Case("Case II", "single", np.array([[0, -1], [-1, 0]]), [0, 1]),
        Case("Case III", "two_module", w3, [0, 1, 2]),
    ]


class Param(NamedTuple):
    key: str  # the setting
    low: float
    high: float
    log: bool  # searched (and penalised) on a log scale
    prior: float  # the reference value the penalty pulls towards


PARAMS = {
    "no_load_speed": Param("motor.no_load_speed", 0.2, 4 * np.pi, True, 0.5 * np.pi),  # Table III 0.5 pi rad/s
    "damping": Param("motor.damping", 0.0, 0.3, False, 0.0),  # N m s / rad, gear train viscous loss
    "frictionloss": Param("motor.frictionloss", 0.0, 0.3, False, 0.0),  # N m, gear train Coulomb loss
    "armature": Param("motor.armature", 0.001, 0.1, True, 0.01),  # kg m^2, rotor inertia through the gear
}


def initial_states(case: Case, n: int, seed: int) -> np.ndarray:
    """Random initial CPG states (u in [-8, 8], v in [0, 3]); stand-alone: CPG 1 stays at rest."""
    r = np.random.default_rng(seed)
    x0 = np.stack([r.uniform(-8, 8, n), r.uniform(0, 3, n), r.uniform(-8, 8, n), r.uniform(0, 3, n)], 1)
    if case.label == "stand-alone":  # only CPG 0 drives its joint; the other joint is held by its motor
        x0[1] = 0.0
    return x0


def rhythm(outputs: np.ndarray, used: list[int], dt: float) -> tuple[float, list[float]]:
    """(frequency of the first used CPG, phase differences of neighbours in the loop) over the second half."""
    out = outputs[len(outputs) // 2 :]
    freq = gait.frequency(out[:, used[0]], dt)
    k = len(used)
    pairs = [] if k == 1 else [(0, 1)] if k == 2 else [(i, (i + 1) % k) for i in range(k)]
    return freq, [gait.phase_difference(out[:, used[a]], out[:, used[b]], dt) for a, b in pairs]


def measure(values: np.ndarray, names: list[str], base: settings.Typed, seed: int = 0):
    """Frequencies (P, 4) and phase differences (P, 4, up to 3; NaN where none) of the four cases for
    each of the P parameter sets ``values`` (P, len(names)), as one cpu-backend batch per case."""
    from ..sim.cpu import CpuBackend

    P = len(values)
    freqs, phases = np.zeros((P, 4)), np.full((P, 4, 3), np.nan)
    for c, case in enumerate(cases()):
        morph = morphology.load(case.config)
        models = [mjcf.build_model(morph, _cfg(base, names, v), connection_sensors=False) for v in values]
        ep = episode.make_episode(models[0], morph, base)
        x0 = initial_states(case, morph.num, seed)
        g = Genome(
            jnp.asarray(np.tile(case.weights, (P, 1, 1)), jnp.int8), jnp.asarray(np.tile(x0, (P, 1, 1)), jnp.float32)
        )
        cpu = CpuBackend(models[0], ep, models=models)
        _, outputs = cpu.evaluate(g, outputs=True)
        cpu.close()
        for p in range(P):
            f, ph = rhythm(outputs[p], case.used, ep.control_dt)
            freqs[p, c] = f
            phases[p, c, : len(ph)] = ph
    return freqs, phases


def _cfg(base, names, v):
    return settings.override(base, {PARAMS[n].key: float(x) for n, x in zip(names, v, strict=True)})


def phase_error(phases: np.ndarray) -> np.ndarray:
    """Per case, the largest distance (rad, modulo 2 pi) of its phase differences from the paper's;
    either travelling direction counts for the loop of Case III (2 pi / 3 or 4 pi / 3)."""
    err = np.zeros(phases.shape[:2])
    for c, case in enumerate(cases()):
        target = PAPER[case.label][1]
        if target is None:
            continue
        ph = phases[:, c, : 1 if len(case.used) == 2 else len(case.used)]
        targets = [target] if len(case.used) == 2 else [target, 2 * np.pi - target]
        d = [np.abs(np.angle(np.exp(1j * (ph - t)))).max(axis=1) for t in targets]
        err[:, c] = np.nan_to_num(np.min(d, axis=0), nan=np.pi)  # no rhythm: as far off as can be
    return err


def loss(freqs, phases, values, names, targets=None, prior_weight: float = 0.01, phase_weight: float = 0.1):
    """Sum over cases of the squared relative frequency error, plus ``phase_weight`` x squared phase
    error, plus ``prior_weight`` x the squared distance of each parameter from its prior (in log
    units for log parameters, in units of its range for the others). A case that does not oscillate
    costs as much as being 100% off."""
    targets = np.array([f for f, _ in PAPER.values()]) if targets is None else np.asarray(targets)
    rel = np.where(freqs > 0, (freqs - targets) / targets, 1.0)
    out = np.sum(rel**2, axis=1) + phase_weight * np.sum(phase_error(phases) ** 2, axis=1)
    return out + prior_weight * np.sum(_prior_distance(values, names) ** 2, axis=1)


def _prior_distance(values, names):
    cols = []
    for i, n in enumerate(names):
        p = PARAMS[n]
        cols.append(np.log(values[:, i] / p.prior) if p.log else (values[:, i] - p.prior) / (p.high - p.low))
    return np.stack(cols, axis=1)


def sample(names: list[str], n: int, rng: np.random.Generator, around=None, spread: float = 1.0) -> np.ndarray:
    """n parameter sets, uniform over the ranges (log-uniform for log parameters); ``around`` a set:
    within ``spread`` of the range's width (in log units for log parameters) of it, clipped to the ranges."""
    cols = []
    for i, name in enumerate(names):
        p = PARAMS[name]
        lo, hi = (np.log(p.low), np.log(p.high)) if p.log else (p.low, p.high)
        if around is None:
            x = rng.uniform(lo, hi, n)
        else:
            c = np.log(around[i]) if p.log else around[i]
            x = np.clip(c + rng.uniform(-spread, spread, n) * (hi - lo), lo, hi)
        cols.append(np.exp(x) if p.log else x)
    return np.stack(cols, axis=1)


class Fit(NamedTuple):
    names: list[str]
    best: np.ndarray  # (len(names),)
    values: np.ndarray  # (P, len(names)) every set evaluated
    losses: np.ndarray  # (P,)
    freqs: np.ndarray  # (P, 4)
    phases: np.ndarray  # (P, 4, 3)


def fit(names, base, rounds=(64, 32, 32), seed: int = 0, targets=None, **loss_kw) -> Fit:
    """Random search: a batch over the whole ranges, then batches around the best so far, each one
    cpu-backend batch per case; every evaluated set is kept."""
    rng = np.random.default_rng(seed)
    V, L, F, Ph = [], [], [], []
    best, spread = None, 0.25
    for n in rounds:
        v = sample(names, n, rng, best, spread)
        if best is not None:
            v[0] = best  # re-measured with its batch: one program per batch, same numbers
        f, ph = measure(v, names, base)
        lo = loss(f, ph, v, names, targets, **loss_kw)
        for acc, x in zip((V, L, F, Ph), (v, lo, f, ph), strict=True):
            acc.append(x)
        allv, alll = np.concatenate(V), np.concatenate(L)
        best, spread = allv[np.argmin(alll)], spread / 2
    return Fit(list(names), best, np.concatenate(V), np.concatenate(L), np.concatenate(F), np.concatenate(Ph))


def constrained(result: Fit, tolerance: float = 2.0) -> dict:
    """Per parameter, the span (min, max) of the sets whose loss is within ``tolerance`` x the best:
    a parameter the data pin down has a narrow span; one they do not, a wide one."""
    good = result.losses <= tolerance * result.losses.min()
    return {
        n: (float(result.values[good, i].min()), float(result.values[good, i].max()))
        for i, n in enumerate(result.names)
    }
