"""The genome (§III-D-1): CPG connection weights in {-1, 0, 1} and initial CPG states; with sensory
inputs (ours, not the paper's), each CPG's weights on its block's signals, in {-1, 0, 1} too."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..settings import SENSOR_AXES, Typed


class Genome(NamedTuple):
    weights: jax.Array  # int8 (..., num, num), zero diagonal
    init: jax.Array  # float32 (..., num, 4): u1, v1, u2, v2 at t = 0
    sensor: jax.Array | None = None  # int8 (..., num, S): weight of each CPG's block signals; None: none


def signals(settings: Typed) -> int:
    """S, the body signals each CPG feels (3 per ``sensory.inputs`` entry; 0 for the paper's CPG)."""
    return SENSOR_AXES * len(settings.sensor_inputs)


def bounds(settings: Typed) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of (u1, v1, u2, v2): u in [-8, 8], v in [0, 3]."""
    c = settings.cpg
    lo = np.array([c.u_min, c.v_min, c.u_min, c.v_min], np.float32)
    hi = np.array([c.u_max, c.v_max, c.u_max, c.v_max], np.float32)
    return lo, hi


def random(key: jax.Array, lo, hi, mask, n_signals: int = 0, start: str = "random") -> Genome:
    """One random genome: weights uniform over {-1, 0, 1} where ``mask`` allows, states
    uniform in [lo, hi] (§III-D-2); ``n_signals``: sensor weights uniform over {-1, 0, 1} too, or 0
    (``start="zero"``: the paper's CPG at first, the feedback entering by mutation)."""
    k_w, k_i = jax.random.split(key)
    num = mask.shape[0]
    weights = jax.random.randint(k_w, (num, num), -1, 2).astype(jnp.int8) * jnp.asarray(mask, jnp.int8)
    init = jax.random.uniform(k_i, (num, 4), jnp.float32, jnp.asarray(lo), jnp.asarray(hi))
    sensor = None  # drawn from a key of its own: the paper's genome draws stay as they were
    if n_signals and start == "zero":
        sensor = jnp.zeros((num, n_signals), jnp.int8)
    elif n_signals:
        sensor = jax.random.randint(jax.random.fold_in(key, 2), (num, n_signals), -1, 2).astype(jnp.int8)
    return Genome(weights.astype(jnp.int8), init, sensor)


def allowed(num: int) -> np.ndarray:
    """Which weights evolve: every pair but the diagonal (no self-connection)."""
    return 1 - np.eye(num, dtype=np.int8)


def mirror_tables(pairs, num: int) -> tuple[np.ndarray, np.ndarray]:
    """(perm, half) of a mirror map: perm[i] is the CPG facing i; half marks the evolved half
    (the first CPG of each pair)."""
    perm, half = np.arange(num), np.zeros(num, bool)
    for i, j in pairs:
        perm[i], perm[j], half[i] = j, i, True
    return perm, half


def symmetrize(weights: jax.Array, perm: np.ndarray, half: np.ndarray) -> jax.Array:
    """§V-A: rows of the evolved half are kept; the facing CPG j = perm[i] gets
    weight_{perm i, perm k} = weight_{i k} (the half's connections, applied symmetrically)."""
    mirrored = weights[perm][:, perm]
    return jnp.where(jnp.asarray(half)[:, None], weights, mirrored)


def population(key: jax.Array, size: int, num: int, settings: Typed, mask=None) -> Genome:
    """``size`` random genomes of ``num`` CPGs."""
    lo, hi = bounds(settings)
    mask = allowed(num) if mask is None else mask
    n, start = signals(settings), settings.sensory.start
    return jax.vmap(lambda k: random(k, lo, hi, mask, n, start))(jax.random.split(key, size))


def to_json(g: Genome) -> dict:
    out = {"weights": np.asarray(g.weights).astype(int).tolist(), "init": np.asarray(g.init).astype(float).tolist()}
    if g.sensor is not None:
        out["sensor"] = np.asarray(g.sensor).astype(int).tolist()
    return out


def check_signals(g: Genome, n_signals: int) -> Genome:
    """``g``, if it fits an episode whose CPGs feel ``n_signals`` body signals: a genome without sensor
    weights feels nothing; one with them must have that many (else one line)."""
    from ..errors import MtranError

    have = None if g.sensor is None else g.sensor.shape[-1]
    if have is not None and have != n_signals:
        want = f"sensory.inputs with {n_signals} signals" if n_signals else "sensory.inputs=none (the paper's CPG)"
        raise MtranError(f"genome: sensor weights for {have} body signals, but the settings have {want}")
    return g


def _not_a_number(x, at=()):
    """(the index, the value) of the first entry of nested lists that is not a JSON number, or None."""
    if isinstance(x, list):
        for k, v in enumerate(x):
            if (bad := _not_a_number(v, (*at, k))) is not None:
                return bad
        return None
    return None if isinstance(x, int | float) and not isinstance(x, bool) else (at, x)


def from_json(d: dict, num: int, batch: bool = False) -> Genome:
    """A genome read from a file (``batch``: a list of them), checked: the shapes of ``num`` CPGs,
    weights in {-1, 0, 1} with a zero diagonal, finite float32 initial states; anything else is an
    MtranError naming the entry."""
    from ..errors import MtranError

    if not isinstance(d, dict):
        raise MtranError(f"genome: expected an object with 'weights' and 'init', got {type(d).__name__}")
    for name in ("weights", "init", "sensor"):  # numpy would take true as 1 and "1" as 1
        if (at := _not_a_number(d.get(name, []))) is not None:
            raise MtranError(f"genome: {name}{''.join(f'[{k}]' for k in at[0])} = {at[1]!r}: not a JSON number")
    try:  # float64 first: an int8 cast would turn 0.5 into 0 and 300 into an OverflowError
        w = np.asarray(d["weights"], np.float64)
        i = np.asarray(d["init"], np.float64)
    except (KeyError, TypeError, ValueError) as e:
        raise MtranError(f"genome: expected 'weights' and 'init' arrays ({e})") from None
    lead = w.shape[:1] if batch else ()
    if w.shape != (*lead, num, num) or i.shape != (*lead, num, 4):
        need = f"({'K, ' * batch}{num}, {num}) and ({'K, ' * batch}{num}, 4)"
        raise MtranError(f"genome: shapes {w.shape} and {i.shape} do not fit {num} CPGs (need {need})")
    s = _sensor(d, (*lead, num))
    with np.errstate(over="ignore"):  # a value past float32's range becomes inf: refused below
        f32 = i.astype(np.float32)
    for name, x, what, bad in (
        ("weights", w, "must be -1, 0 or 1", ~np.isin(w, (-1, 0, 1))),
        ("weights", w, "must be 0: a CPG does not connect to itself", (w != 0) & np.eye(num, dtype=bool)),
        ("init", i, "not a finite float32", ~np.isfinite(f32)),
        ("sensor", s, "must be -1, 0 or 1", ~np.isin(s, (-1, 0, 1)) if s is not None else np.zeros(0, bool)),
    ):
        if bad.any():
            at = tuple(int(k) for k in np.argwhere(bad)[0])
            raise MtranError(f"genome: {name}{''.join(f'[{k}]' for k in at)} = {x[at]:g}: {what}")
    sensor = None if s is None else jnp.asarray(s.astype(np.int8))
    return Genome(jnp.asarray(w.astype(np.int8)), jnp.asarray(f32), sensor)


def _sensor(d: dict, lead: tuple) -> np.ndarray | None:
    """The optional sensor weights of a genome file, as float64 (checked by the caller), or None."""
    from ..errors import MtranError

    if "sensor" not in d:
        return None
    try:
        s = np.asarray(d["sensor"], np.float64)
    except (TypeError, ValueError) as e:
        raise MtranError(f"genome: expected a 'sensor' array ({e})") from None
    if s.ndim != len(lead) + 1 or s.shape[:-1] != lead or s.shape[-1] % SENSOR_AXES:
        raise MtranError(
            f"genome: sensor shape {s.shape} does not fit (need ({', '.join(map(str, lead))}, S), S = 3 per input)"
        )
    return s
