"""Fitness (eq. 7) and its components, computed from the COM path, the energy and CPG counts.

Pure JAX; both backends call these same functions.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

WORST = -1.0e6  # fitness of an individual whose simulation failed (non-finite or out of bounds)


class Metrics(NamedTuple):
    fitness: jnp.ndarray
    length: jnp.ndarray  # m, COM horizontal displacement over the episode
    width: jnp.ndarray  # m, largest deviation of the COM path from the start-end line
    loss: jnp.ndarray  # J, sum over joints of the integral of |torque * angular velocity|
    frequency: jnp.ndarray  # Hz, mean oscillation frequency of the CPG outputs
    speed: jnp.ndarray  # m/s, length / duration
    valid: jnp.ndarray  # bool


def length_width(path: jnp.ndarray, heading: str = "free"):
    """length and width of a horizontal COM path (T, 2).

    free: length = |end - start|; width = max distance of the path from the straight line
    through start and end (from the start point when length < 1 cm).
    fixed: length = displacement along +x; width = max |y - y_start|.
    """
    rel = path - path[0]
    if heading == "fixed":
        return rel[-1, 0], jnp.max(jnp.abs(rel[:, 1]))
    chord = rel[-1]
    length = jnp.linalg.norm(chord)
    unit = chord / jnp.maximum(length, 1e-9)
    cross = jnp.abs(rel[:, 0] * unit[1] - rel[:, 1] * unit[0])  # distance from the line
    dist = jnp.linalg.norm(rel, axis=1)  # distance from the start point
    width = jnp.where(length < 0.01, jnp.max(dist), jnp.max(cross))
    return length, width


def fitness(length, width, loss, num: int, a=200.0, b=250.0, c=0.47):
    """fitness = a length - b width - c loss / num.  # eq (7)"""
    return a * length - b * width - c * loss / num


def summarize(path, loss, crossings, counted_seconds: float, seconds: float, valid, num: int, coeffs, heading="free"):
    """Metrics of one episode; an invalid episode gets the WORST fitness."""
    length, width = length_width(path, heading)
    fit = fitness(length, width, loss, num, *coeffs)
    ok = valid & jnp.isfinite(fit)
    freq = jnp.mean(crossings) / (2.0 * counted_seconds)  # two sign changes per cycle
    nan = jnp.nan
    return Metrics(
        fitness=jnp.where(ok, fit, WORST),
        length=jnp.where(ok, length, nan),
        width=jnp.where(ok, width, nan),
        loss=jnp.where(ok, loss, nan),
        frequency=jnp.where(ok, freq, nan),
        speed=jnp.where(ok, length / seconds, nan),
        valid=ok,
    )
