"""The mjx and warp backends: one individual's episode as a ``lax.scan`` of MJX steps, the population
by ``vmap``; ``impl`` is MJX's implementation: ``jax`` (XLA) or ``warp`` (MuJoCo Warp's kernels, where
``mjx.step``'s batching rule makes the whole population one Warp call).

The model is built and ``mjx.put_model`` called once; ``MjxBackend.evaluate`` is a jitted function
of a batch of genomes whose shape fixes the compilation (new genomes of the same shape never
recompile). The episode's rules are those of ``episode``.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import io
import sys
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from ..model import episode as E
from . import worlds as W

with contextlib.redirect_stdout(io.StringIO()):  # mjx prints when optional warp is absent
    from mujoco import mjx
if (
    "warp" in sys.modules
):  # Warp's start banner and per-module load lines: warnings only (the progress line stays readable)
    sys.modules["warp"].config.log_level = sys.modules["warp"].LOG_WARNING
    sys.modules["warp"].config.quiet = True
from ..model.fitness import Metrics
from ..model.genome import Genome

_forward = jax.jit(mjx.forward)  # one wrapper: its compiled programs are reused by every evaluator of a process

# MuJoCo Warp's overflow bits that mean lost data (contacts, constraint rows); the iteration-limit bits
# (1 << 9, 1 << 10) only say the solver stopped at its iteration count, as the jax impl always may
DROPPED = (1 << 0) | (1 << 1) | (1 << 2) | (1 << 3) | (1 << 4) | (1 << 5) | (1 << 7) | (1 << 8)


def put_model(mjm: mujoco.MjModel, device, impl: str):
    """``mjx.put_model``; for warp, quiet: Warp's module-load lines off and its overflow prints off
    (overflow is read from the data and reported by the run, one line naming the setting to raise)."""
    if impl != "warp":
        return mjx.put_model(mjm, device=device)
    mx = mjx.put_model(mjm, device=device, impl="warp")
    return mx.replace(opt=mx.opt.replace(_impl=mx.opt._impl.replace(warn_overflow=0)))


class Sizes(NamedTuple):
    """Warp's preallocated constraint sizes: contacts per world (the pool is their total over the
    batch) and constraint rows per world."""

    contacts: int
    rows: int


def warp_sizes(mjm: mujoco.MjModel, contacts: int = 0, rows: int = 0) -> Sizes:
    """Sizes from the settings, 0 meaning from the structure: 4 contacts per colliding geom (a
    block on the ground touches at up to 4 points), and per contact 2 (condim - 1) pyramid rows
    plus the welds' 6, one per limited joint and per frictional dof."""
    ngeom = int(np.sum((mjm.geom_contype != 0) | (mjm.geom_conaffinity != 0)))
    contacts = contacts or 4 * ngeom
    condim = int(mjm.geom_condim.max()) if mjm.ngeom else 3
    auto = (
        contacts * max(1, 2 * (condim - 1))
        + 6 * mjm.neq
        + int(mjm.jnt_limited.sum())
        + int(np.sum(mjm.dof_frictionloss > 0))
    )
    return Sizes(contacts, rows or auto)


def model_digest(mjm: mujoco.MjModel) -> str:
    """SHA-256 of the compiled model's binary: two models are one for Warp's kernels where it is equal."""
    import hashlib

    buf = np.zeros(mujoco.mj_sizeModel(mjm), np.uint8)
    mujoco.mj_saveModel(mjm, None, buf)
    return hashlib.sha256(buf).hexdigest()


BUILT: dict[tuple, tuple[tuple[str, int], ...]] = {}  # (model digest, Warp device, sizes) -> the variants built


def build_warp_kernels(mjm: mujoco.MjModel, device, sizes: Sizes, strict: bool = False) -> tuple[tuple[str, int], ...]:
    """Build the MuJoCo Warp modules a step of ``mjm`` needs, in parallel on every core; returns the
    variants built: (module name, block size asked, 0 for Warp's default).

    Warp builds a module the first time one of its kernels launches, one module after another (on a
    GPU, inside the first call's graph capture): an empty kernel cache then costs the first generation
    minutes. ``_launches`` names every module a step launches and the block size of each launch: on a
    GPU a module is built once per block size (MuJoCo Warp asks several), on the CPU all are one. The
    modules are then built on a thread per core (a module's sizes in turn), and the first real step
    loads them from Warp's cache. Any failure leaves the modules to build at their first launch, as
    without this (``strict`` raises it instead, for a benchmark to see); MTRAN_WARP_PRELOAD=0 turns it
    off (to time the difference)."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    import warp as wp

    if os.environ.get("MTRAN_WARP_PRELOAD", "1") == "0":
        return ()
    dev = wp.device_from_jax(device)
    key = (model_digest(mjm), str(dev), sizes)
    if key in BUILT:
        return BUILT[key]
    sizes_of: dict = {}  # module -> its block sizes, built in turn (one module is never built twice at once)

    def build(module):  # block size 0: the one a launch that names none gets
        for dim in sizes_of[module]:
            wp.force_load(device=dev, modules=[module], block_dim=dim, max_workers=0)

    try:
        variants = _launches(mjm, dev, sizes)
        for (_, dim), module in variants.items():
            sizes_of.setdefault(module, []).append(dim)
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            list(pool.map(build, sizes_of))  # a module no real launch reaches may fail: left to the lazy path
    except Exception:  # noqa: BLE001 - an optimisation only: the lazy build stays correct
        if strict:
            raise
        return ()
    BUILT[key] = tuple(variants)
    return BUILT[key]


def _launches(mjm: mujoco.MjModel, dev, sizes: Sizes) -> dict:
    """{(module name, block size asked or 0): module} of every launch of one step of one world, run with
    its launches recorded instead of run (each loop and branch body once): the same modules for any
    batch (the constraint rows change some)."""
    import warp as wp
    from mujoco.mjx.third_party import mujoco_warp as mjw

    variants: dict = {}

    def record(kernel, *args, block_dim=None, **kwargs):
        variants[(kernel.module.name, int(block_dim or 0))] = kernel.module

    def loop_once(condition, while_body, stream=None, **kwargs):
        while_body(**kwargs)

    def both_branches(condition, on_true=None, on_false=None, stream=None, **kwargs):
        for branch in (on_true, on_false):
            if callable(branch):
                branch(**kwargs)

    real = wp.launch, wp.launch_tiled, wp.capture_while, wp.capture_if
    wp.launch = wp.launch_tiled = record
    wp.capture_while, wp.capture_if = loop_once, both_branches
    try:
        with wp.ScopedDevice(dev), contextlib.redirect_stdout(io.StringIO()):  # its overflow prints
            d = mjw.make_data(mjm, nworld=1, naconmax=sizes.contacts, njmax=sizes.rows)
            m = mjw.put_model(mjm)
            m.opt.warn_overflow = 0  # as put_model's: the kernels that read it are built by its value
            mjw.step(m, d)
    finally:
        wp.launch, wp.launch_tiled, wp.capture_while, wp.capture_if = real
    return variants


def initial_data(mjm: mujoco.MjModel, mx, impl: str = "jax", nworld: int = 1, sizes: Sizes | None = None):
    """The episode's start state: the 'init' keyframe after one forward pass (jitted: eagerly,
    ``mjx.forward`` would dispatch hundreds of small programs in every process)."""
    dev = jax.local_devices()[0]
    if impl == "warp":
        sizes = sizes or warp_sizes(mjm)
        build_warp_kernels(mjm, dev, sizes)
        d = mjx.make_data(mjm, device=dev, impl="warp", naconmax=nworld * sizes.contacts, njmax=sizes.rows)
    else:
        d = mjx.make_data(mjm, device=dev)
    d = d.replace(qpos=jnp.asarray(mjm.key("init").qpos, d.qpos.dtype))
    return _forward(mx, d)


class Step(NamedTuple):
    """What a recorded episode keeps of each control step."""

    qpos: jax.Array
    velocity: jax.Array
    output: jax.Array
    coupling: jax.Array
    com: jax.Array
    torque: jax.Array


def in_world(mx, d0, qadr, subtree, world: W.World):
    """The model and start state of a perturbed world (``worlds``): its model fields, and the start
    state with the joint angles offset, after one forward pass."""
    mx = mx.replace(**W.model_fields(world, {f: getattr(mx, f) for f in W.FIELDS}, subtree))
    return mx, mjx.forward(mx, d0.replace(qpos=d0.qpos.at[qadr].add(world.angles)))


class _Physics:
    """The control step's physics on MJX (``E.Physics``) for one individual of a vmapped batch: state =
    (MJX data, the loss so far, warp's overflow bits)."""

    def __init__(self, ep: E.Episode, mxw, start, world, root: int, warp: bool, record: bool):
        self.ep, self.mxw, self.start, self.world = ep, mxw, start, world
        self.root, self.warp, self.record = root, warp, record
        self.qadr, self.dadr = np.asarray(ep.qadr), np.asarray(ep.dadr)

    def sensed(self, state):
        return E.sensing(self.ep, state[0].qpos[self.qadr], state[0].sensordata)

    def advance(self, state, ctrl, t):
        (d, loss, ovf), ep, dadr = state, self.ep, self.dadr
        d = d.replace(ctrl=ctrl, qacc_warmstart=jnp.zeros_like(d.qacc_warmstart))  # cold start, as every backend
        if self.world is not None:
            d = d.replace(xfrc_applied=d.xfrc_applied.at[self.root, :3].set(W.pushing(self.world, t)))

        def substep(c, _):
            d, loss = c
            omega = d.qvel[dadr]  # the velocity the step's actuator force comes from
            d = mjx.step(self.mxw, d)
            return (d, loss + E.power(ep, d.sensordata, omega)), None

        (d, loss), _ = jax.lax.scan(substep, (d, loss), None, length=ep.n_sub, unroll=ep.unroll_substeps)
        if self.warp:
            ovf = ovf | d._impl.overflow.reshape(()).astype(jnp.int32)
        return (d, loss, ovf), True  # no reset on MJX: the clock always moves on

    def body(self, state):
        d, ep = state[0], self.ep
        return d.qpos, d.qvel, d.sensordata[ep.com_adr : ep.com_adr + 3]

    def keep(self, state, ctrl, carry, valid, t):
        if not self.record:
            return None
        d, ep = state[0], self.ep
        force = d.sensordata[ep.force_adr : ep.force_adr + ep.num]
        com = d.sensordata[ep.com_adr : ep.com_adr + 3]
        return Step(d.qpos, d.qvel[self.dadr], ctrl, carry.cpg[:, 0], com, force)

    def idle(self, state, valid):
        d, loss, ovf = state
        return d.where(~valid, self.start), loss, ovf  # a failed one idles at the start state


UNREAD: list = []  # the last warp evaluation outside a trace, kept for settle_at_exit to wait on


@functools.cache
def settle_at_exit() -> None:
    """Once per process: at exit, wait for the device work still in flight (the arrays alive and the last
    warp evaluation, even if dropped). A process that ends while a Warp call still runs otherwise hangs
    in XLA's teardown of its CPU client, whose thread pool then never joins."""

    def settle():
        for a in [*jax.tree.leaves(UNREAD), *jax.live_arrays()]:
            try:
                a.block_until_ready()
            except Exception:  # noqa: BLE001 - a deleted or failed array: nothing left to wait for
                pass

    atexit.register(settle)


def make_episode_fn(mjm: mujoco.MjModel, ep: E.Episode, impl: str = "jax", nworld: int = 1, sizes=None, record=False):
    """episode(genome, world=None) -> (Metrics, overflow bits) of one individual, vmapped over
    ``nworld`` of them (warp sizes its contact pool by it); with ``record`` also the per-step
    ``Step``. A ``world`` (``worlds.World``) perturbs the model, the start state and pushes the root."""
    dev = jax.local_devices()[0]  # MJX's default is jax.devices()[0], maybe another process's
    with jax.ensure_compile_time_eval():  # concrete even when built inside a trace (the batch size is known there)
        mx = put_model(mjm, dev, impl)
        d0 = initial_data(mjm, mx, impl, nworld, sizes)
        com0 = np.asarray(d0.sensordata[ep.com_adr : ep.com_adr + 3])
    qadr = np.asarray(ep.qadr)  # numpy: a constant of any trace that uses the function
    warp = impl == "warp"
    if warp:
        settle_at_exit()
    subtree = W.subtrees(mjm)
    root = W.root_body(mjm)

    def episode(genome: Genome, world: W.World | None = None):
        mxw, start = (mx, d0) if world is None else in_world(mx, d0, qadr, subtree, world)
        physics = _Physics(ep, mxw, start, world, root, warp, record)

        def control_step(c, t):
            state, carry, xy = c
            carry, xy, state, kept = E.control_step(ep, physics, genome, carry, xy, state, t)
            return (state, carry, xy), (xy, kept)

        carry0 = E.start(ep, genome)
        xy0 = start.sensordata[ep.com_adr : ep.com_adr + 2]
        c0 = ((start, carry0.loss, jnp.int32(0)), carry0, xy0)
        ts = jnp.arange(ep.n_ctrl)
        ((_, loss, ovf), carry, _), (path, steps) = jax.lax.scan(control_step, c0, ts, unroll=ep.unroll)
        metrics = E.finish(ep, jnp.concatenate([xy0[None], path]), carry._replace(loss=loss))
        return (metrics, ovf & DROPPED, steps) if record else (metrics, ovf & DROPPED)

    episode.com0 = com0
    return episode


class MjxBackend:
    """``evaluate(genomes, worlds=None) -> Metrics`` over any leading batch shape, jitted (it may also be traced
    inside a larger jitted program: ``traced``); ``record(genome)``; ``overflow`` after an
    evaluation: how many individuals lost contacts or constraint rows (warp only).

    With more than one device (mjx only: XLA does not partition Warp's calls, it replicates them, so
    warp runs on the first device) the flattened population axis is sharded over a ``jax.sharding.Mesh``
    of them (``NamedSharding``, axis 'pop'), padded to a multiple of the device count; the metrics
    are gathered onto every device, so the reductions that follow do not depend on the layout.
    """

    traced = True

    def __init__(self, mjm: mujoco.MjModel, ep: E.Episode, devices=None, impl: str = "jax", sizes: Sizes | None = None):
        self.mjm, self.ep, self.impl, self.name = mjm, ep, impl, "mjx" if impl == "jax" else impl
        self.sizes = sizes if impl != "warp" else (sizes or warp_sizes(mjm))
        self.devices = list(devices or jax.local_devices())
        if impl == "warp":  # XLA does not partition Warp's calls: sharded, every device would run the whole batch
            self.devices = self.devices[:1]
        self.mesh = Mesh(np.array(self.devices), ("pop",)) if len(self.devices) > 1 else None
        self.evaluate_with_overflow = jax.jit(self._evaluate)

    @functools.lru_cache(maxsize=8)  # noqa: B019  (one episode program per batch size, per backend)
    def _batched(self, nworld: int):
        per_device = nworld // len(self.devices)
        return jax.vmap(make_episode_fn(self.mjm, self.ep, self.impl, per_device, self.sizes))

    def _evaluate(self, genomes: Genome, worlds: W.World | None = None):
        lead = genomes.weights.shape[:-2]
        flatten = lambda x: x.reshape((-1,) + x.shape[len(lead) :])  # noqa: E731
        flat = jax.tree.map(flatten, (genomes, worlds))  # worlds: one per genome, the same leading shape
        n = flat[0].weights.shape[0]
        if self.mesh is not None:
            pad = (-n) % len(self.devices)
            flat = jax.tree.map(lambda x: jnp.concatenate([x, x[:pad]]), flat)
            flat = jax.lax.with_sharding_constraint(flat, NamedSharding(self.mesh, P("pop")))
        out, ovf = self._batched(flat[0].weights.shape[0])(*flat)
        if self.mesh is not None:  # metrics whole on every device: the GA's sums then run in one order on any layout
            out, ovf = jax.lax.with_sharding_constraint((out, ovf), NamedSharding(self.mesh, P()))
        out = jax.tree.map(lambda x: x[:n].reshape(lead + x.shape[1:]), out)
        return out, jnp.sum(ovf[:n] != 0)

    def evaluate(self, genomes: Genome, worlds: W.World | None = None) -> Metrics:
        out = self.evaluate_with_overflow(genomes, worlds)[0]
        if self.impl == "warp" and not isinstance(out.fitness, jax.core.Tracer):
            UNREAD[:] = [out]  # waited on at exit, read or not
        return out

    def record(self, genome: Genome):
        """(Metrics, Trajectory) of one individual on this backend (connection forces: NaN, the
        cpu backend's record has them)."""
        from ..model import cpg as C
        from .simulate import Trajectory

        if getattr(self, "_recorder", None) is None:  # built and compiled once per backend object
            episode = make_episode_fn(self.mjm, self.ep, self.impl, 1, self.sizes, record=True)
            self._recorder = (episode, jax.jit(jax.vmap(episode)))
        episode, run = self._recorder
        m, _, s = jax.device_get(run(jax.tree.map(lambda x: jnp.asarray(x)[None], genome)))
        m, s = jax.tree.map(lambda x: np.asarray(x[0]), (m, s))
        ep, T = self.ep, self.ep.n_ctrl
        qpos = s.qpos.astype(np.float64)
        feed = s.coupling @ np.asarray(genome.weights, np.float32).T  # W y at each step
        traj = Trajectory(
            time=np.arange(1, T + 1) * ep.control_dt,
            qpos=qpos,
            angles=qpos[:, ep.qadr],
            velocity=s.velocity.astype(np.float64),
            output=s.output.astype(np.float64),
            coupling=np.asarray(C.coupling(jnp.asarray(feed), ep.num), np.float64),  # s1 of eq (3)
            com=np.concatenate([episode.com0[None], s.com]).astype(np.float64),
            torque=s.torque.astype(np.float64),
            connection_force=np.full(T, np.nan),
        )
        return m, traj

    def close(self):
        pass
