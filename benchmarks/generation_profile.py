"""Where one generation's time goes on a backend, each part timed alone at the run's batch shape.

- ``build`` (warp): Warp's modules built on every core before the first step (``build_warp_kernels``;
  its seconds hold the whole build only from an empty kernel cache, ``WARP_CACHE_PATH``), how many
  module variants (one per block size a launch asks), and ``late``: the variants the physics and the
  evaluation then loaded that the build had not (MJX's own FFI module is expected there; on the CPU,
  ``--cpu-blocks`` gives each block size its own module variant, as a GPU does).
- ``physics``: MuJoCo alone on the same model and batch (a sine on every joint for the controls, no
  CPG, no episode rules): the floor the evaluation cannot go under (mjx and warp only).
- ``evaluate``: the backend's evaluation (physics, the CPG, the episode's rules, the idle reset).
- ``ga``: the optimizer's ask and tell alone (jitted, as the run does).
- ``step``: the generation step the run loop calls (ask, evaluate, tell; one program on mjx and warp;
  with ``--set fitness.replicas=K``, K perturbed worlds per genome, as the run has).
- ``loop``: a run's generation as ``mtran evolve`` spends it (``--repeats`` + 1 generations with a run
  folder): the wall time between generation ends, checkpoint, metrics and callbacks included, and
  what of it lies outside the step.

Each part's compilation is reported apart from its steady time (the best of ``--repeats``).

  python benchmarks/generation_profile.py --config four_legged --population 150 --backend warp --out p.json
"""

from __future__ import annotations

import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

import mtran_jax  # noqa: F401  (process defaults first)
from mtran_jax import backends, settings
from mtran_jax.cli import Parser, at_least, output_file, script
from mtran_jax.cli.bench import host_info, run_settings, setup
from mtran_jax.jsonfile import json_text
from mtran_jax.optim import optimizers
from mtran_jax.run import loop, runner
from mtran_jax.sim import mjx as rollout
from mtran_jax.sim import worlds


def timed(fn, *args, repeats: int) -> dict:
    """First call (compilation and first run) apart from the best of ``repeats`` steady calls."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        runs.append(time.perf_counter() - t0)
    return {"first_s": first, "steady_s": min(runs), "runs_s": runs}


def physics_only(mjm, ep, impl: str, pop: int, sizes):
    """A jitted function of per-world phases: the episode's physics steps with sine controls."""
    from mujoco import mjx

    dev = jax.local_devices()[0]
    mx = rollout.put_model(mjm, dev, impl)
    d0 = rollout.initial_data(mjm, mx, impl, pop, sizes)
    lo, hi = (jnp.asarray(mjm.actuator_ctrlrange[:, i], jnp.float32) for i in (0, 1))

    def world(phase):
        def control_step(d, t):
            ctrl = 0.5 * (lo + hi) + 0.25 * (hi - lo) * jnp.sin(2 * jnp.pi * t * ep.control_dt + phase)
            d = d.replace(ctrl=ctrl)
            d, _ = jax.lax.scan(lambda d, _: (mjx.step(mx, d), None), d, None, length=ep.n_sub)
            return d, None

        d, _ = jax.lax.scan(control_step, d0, jnp.arange(ep.n_ctrl))
        return d.qpos

    return jax.jit(jax.vmap(world))


def late_loads():
    """A spy on Warp's module loads: the list it fills with each (module, block size) loaded for the first
    time from now on, and the function that takes the spy off."""
    import warp as wp

    late, real = [], wp.Module.load

    def load(self, device, block_dim=None, *args, **kwargs):
        dim = block_dim if block_dim is not None else self.options["block_dim"]
        if (wp.get_device(device).context, dim) not in self.execs:
            late.append([self.name.rsplit(".", 1)[-1], dim])
        return real(self, device, block_dim, *args, **kwargs)

    wp.Module.load = load
    return late, lambda: setattr(wp.Module, "load", real)


class Stamps:
    """A run-loop callback that notes the time after each generation's callbacks have run."""

    def __init__(self):
        self.times = [time.perf_counter()]

    def before(self, loop):
        return None

    def after(self, loop, metrics):
        self.times.append(time.perf_counter())

    def stopping(self, loop):
        pass


def loop_generation(config: str, cfg, backend: str) -> dict:
    """A whole run with its folder (checkpoints, metrics, the callbacks), no video: the wall time between
    generation ends (the stamping callback runs last) beside the step's own time, in steady state."""
    stamps, train = Stamps(), runner.train

    def stamped(step, lp, total, stop, callbacks=()):
        return train(step, lp, total, stop, [*callbacks, stamps])

    runner.train = stamped  # the runner's own loop, one callback more
    try:
        with tempfile.TemporaryDirectory() as tmp:
            r = runner.finished(runner.evolve(config, f"{tmp}/run", cfg, seeds=[0], backend=backend, video=False))
    finally:
        runner.train = train
    walls = np.diff(stamps.times)[1:]  # the first generation holds the compilation
    step = [h["seconds"] for h in r.history[0]][1:]
    return {"first_s": float(np.diff(stamps.times)[0]), "steady_s": float(np.median(walls)), "runs_s": walls.tolist(),
            "step_s": step, "outside_step_s": float(np.median(walls) - np.median(step))}  # fmt: skip


def main(argv=None) -> dict:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="four_legged")
    ap.add_argument("--population", type=at_least(2), default=150)
    ap.add_argument("--seconds", type=float, default=15.0, help="episode length")
    ap.add_argument("--backend", default="auto", choices=("auto", "cpu", "mjx", "warp"))
    ap.add_argument("--repeats", type=at_least(1), default=3)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a setting, as mtran's")
    ap.add_argument("--cpu-blocks", action="store_true", help="warp on the CPU: a module per block size, as on a GPU")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    if args.cpu_blocks:
        import warp as wp

        wp.config.enable_cpu_blocks = True
    out = output_file(args.out)
    backend = backends.pick(args.backend)
    cfg = run_settings(args.population, args.repeats + 1, args.seconds)
    cfg = settings.override(cfg, ["robustness.worlds=0", *args.set])  # the loop's part: no robustness batch
    morph, mjm, ep = setup(args.config, cfg)
    sizes = runner.pool_sizes(backend, mjm, cfg)
    parts = {}
    if backend == "warp":  # before the backend, whose start state would build them
        t0 = time.perf_counter()
        built = rollout.build_warp_kernels(mjm, jax.local_devices()[0], sizes, strict=True)
        seconds, modules = time.perf_counter() - t0, {name for name, _ in built}
        parts["build"] = {"first_s": seconds, "variants": len(built), "modules": len(modules)}
        late, unspy = late_loads()
    sim = runner.make_backend(backend, mjm, ep, sizes=sizes)
    opt = optimizers.make(cfg.run.optimizer, cfg, morph)
    state = loop.init_state(opt, [0], morph.num)
    pop = jax.jit(jax.vmap(opt.ask))(state.opt)
    if backend != "cpu":
        phases = jnp.linspace(0.0, 2 * np.pi, args.population, endpoint=False)
        parts["physics"] = timed(physics_only(mjm, ep, sim.impl, args.population, sizes), phases, repeats=args.repeats)
        parts["evaluate"] = timed(sim.evaluate_with_overflow, pop, repeats=args.repeats)
        if backend == "warp":
            unspy()
            parts["build"]["late"] = late
    else:
        sim.warmup(pop)
        parts["evaluate"] = timed(sim.evaluate, pop, repeats=args.repeats)
    f = jnp.asarray(np.random.default_rng(0).normal(size=(1, args.population)), jnp.float32)
    ask, tell = jax.jit(jax.vmap(opt.ask)), jax.jit(jax.vmap(opt.tell))
    parts["ga"] = timed(lambda s: tell(s, ask(s), f), state.opt, repeats=args.repeats)
    parts["step"] = timed(loop.make_step(opt, sim, replicas=worlds.replicas(cfg, mjm, ep)), state, repeats=args.repeats)
    sim.close()
    parts["loop"] = loop_generation(args.config, settings.override(cfg, {"ga.generations": args.repeats + 1}), backend)
    steps = args.population * ep.n_ctrl * ep.n_sub
    result = {
        "host": host_info(),
        "config": args.config,
        "backend": backend,
        "population": args.population,
        "episode_seconds": args.seconds,
        "settings": args.set,
        "physics_steps_per_generation": steps * cfg.fitness.replicas,
        "parts": parts,
        "share_of_step": {k: p["steady_s"] / parts["step"]["steady_s"] for k, p in parts.items() if "steady_s" in p},
        "note": "steady_s: best of the repeats after a first call; loop: the median wall between generation "
        "ends of a run with its folder (robustness batch and video off), outside_step_s: that less the step's median",
    }
    text = json_text(result)
    print(text)
    if out:
        out.write_text(text)
    return result


if __name__ == "__main__":
    script(main)
