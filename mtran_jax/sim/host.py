"""The host side of the two MuJoCo C paths (the cpu backend and the single-episode simulation): the CPG
and metrics of a batch jitted once per episode on the CPU, and the episode's start state. Both paths use
these same functions, so one individual is bitwise the same on either."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import mujoco
import numpy as np

from ..model import episode as E


class Host(NamedTuple):
    """The controller and metrics of a batch of individuals, jitted once per episode, on the CPU."""

    start: object
    control: object
    finish: object


@functools.lru_cache(maxsize=16)
def host(ep: E.Episode) -> Host:
    return Host(
        jax.jit(jax.vmap(lambda g: E.start(ep, g))),
        jax.jit(jax.vmap(lambda g, c, a, t: E.control(ep, g, c, a, t), in_axes=(0, 0, 0, None))),
        jax.jit(jax.vmap(lambda p, c: E.finish(ep, p, c))),
    )


def start_state(mjm: mujoco.MjModel, qadr=None, angles=None) -> tuple[mujoco.MjData, np.ndarray]:
    """(data at the 'init' keyframe after one forward pass, its full physics state); ``angles``
    offset the joints at ``qadr`` first (a perturbed world)."""
    d = mujoco.MjData(mjm)
    mujoco.mj_resetDataKeyframe(mjm, d, mjm.key("init").id)
    if angles is not None:
        d.qpos[qadr] += angles
    mujoco.mj_forward(mjm, d)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(mjm, spec))
    mujoco.mj_getState(mjm, d, state, spec)
    return d, state
