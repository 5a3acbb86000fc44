"""One episode behind every backend: the shared rules, cpu = single-episode simulation bitwise, warp
(on the CPU) against mjx and cpu, warp's overflow detection, the backend choice."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mtran_jax import backends, settings
from mtran_jax.cli import fidelity
from mtran_jax.errors import MtranError
from mtran_jax.model import episode, genome
from mtran_jax.robot import mjcf
from mtran_jax.run import callbacks, runner
from mtran_jax.sim import backend, simulate
from mtran_jax.sim.mjx import MjxBackend, Sizes

GAITS = {
    "four_legged": "mtran_jax/gaits/four_legged.json",
    "thread": "mtran_jax/gaits/thread.json",
}


def test_a_pass_through_zero_is_one_crossing():
    sign = jnp.float32(1.0)
    counts = 0
    for out in (0.5, 0.0, 0.0, -0.3, 0.0, -0.1, 0.2):  # + 0 0 - 0 - +: two crossings
        sign, flip = episode.crossing(sign, jnp.float32(out))
        counts += int(flip)
    assert counts == 2
    sign, flip = episode.crossing(jnp.float32(0.0), jnp.float32(-1.0))  # the first sign is no crossing
    assert not bool(flip) and float(sign) == -1.0


@pytest.mark.parametrize("name", sorted(GAITS))
def test_cpu_backend_and_single_episode_simulation_are_bitwise_the_same(name):
    """Committed evolved gaits, 15 s: same float64 physics, same controller, same rules."""
    from pathlib import Path

    morph, doc, g = fidelity.load_genomes(Path(__file__).parent.parent / GAITS[name], top=1)
    cfg = settings.load(saved=doc.get("settings"))
    mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
    ep = episode.make_episode(mjm, morph, cfg)
    cpu = backend.make("cpu", mjm, ep)
    batch = cpu.evaluate(g)
    one, traj = cpu.record(jax.tree.map(lambda x: x[0], g))
    cpu.close()
    for k in batch._fields:
        assert np.asarray(getattr(batch, k))[0].tobytes() == np.asarray(getattr(one, k)).tobytes(), k
    assert bool(one.valid) and traj.angles.shape == (ep.n_ctrl, morph.num)


def test_a_non_finite_controller_idles_the_individual_in_the_simulation_too(two_module):
    morph, mjm, ep, cfg = two_module
    pop = genome.population(jax.random.PRNGKey(0), 2, morph.num, cfg)
    bad = pop._replace(init=pop.init.at[1, 0, 0].set(jnp.nan))
    cpu = backend.make("cpu", mjm, ep)
    m = cpu.evaluate(bad)
    cpu.close()
    one, traj = simulate.run(mjm, ep, jax.tree.map(lambda x: x[1], bad))
    assert not bool(m.valid[1]) and not bool(one.valid)
    np.testing.assert_array_equal(traj.com[-1], traj.com[2])  # every control step restarts from the start state


def test_a_simulation_mujoco_c_resets_is_a_failure_on_the_cpu_backend_and_in_the_simulation(two_module):
    """A motor far too strong for the time step: MuJoCo C finds non-finite accelerations, resets the
    data (clock included) and goes on from the start; the reset body must not pass as a valid gait."""
    morph, _, _, cfg = two_module
    cfg = settings.override(cfg, {"motor.stall_torque": 1e9, "episode.seconds": 0.3})
    mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
    ep = episode.make_episode(mjm, morph, cfg)
    pop = genome.population(jax.random.PRNGKey(0), 2, morph.num, cfg)
    cpu = backend.make("cpu", mjm, ep)
    m = cpu.evaluate(pop)
    cpu.close()
    one, _ = simulate.run(mjm, ep, jax.tree.map(lambda x: x[0], pop))
    assert not np.any(m.valid) and np.all(m.fitness == -1.0e6) and not bool(one.valid)
    dt = ep.n_sub * ep.timestep
    assert episode.clock_kept(ep, 0.3, 0.3 + dt) and not episode.clock_kept(ep, 0.3, 0.3 + dt - ep.timestep)
    assert not episode.clock_kept(ep, 0.3, ep.timestep)  # reset to 0, then one step


@pytest.fixture(scope="module")
def tiny_warp(two_module):
    """The suite's shared MJX shape (two_module, 1 s, 8 genomes of key 0), here on the warp impl (CPU)."""
    morph, mjm, ep, cfg = two_module
    return mjm, ep, genome.population(jax.random.PRNGKey(0), 8, morph.num, cfg)


@pytest.mark.slow
@pytest.mark.xdist_group("mjx")  # one worker: the session's MJX programs compile once, Warp's kernels build once
def test_warp_on_the_cpu_agrees_with_mjx_and_the_cpu_backend(tiny_warp, mjx_evaluate):
    mjm, ep, pop = tiny_warp
    out = {"mjx": jax.device_get(mjx_evaluate(pop))}  # the program the rollout tests compiled
    for name in ("cpu", "warp"):
        b = backend.make(name, mjm, ep)
        out[name] = jax.device_get(b.evaluate(pop))
        b.close()
    assert all(bool(np.all(m.valid)) for m in out.values())
    c, j, w = (np.asarray(out[n].fitness) for n in ("cpu", "mjx", "warp"))
    np.testing.assert_allclose(j, c, atol=5e-3)  # jax impl float32 against MuJoCo C float64 (measured: 2e-4)
    np.testing.assert_allclose(w, c, atol=0.1)  # warp's contact points differ slightly
    np.testing.assert_allclose(np.asarray(out["warp"].loss), np.asarray(out["cpu"].loss), rtol=0.01)


@pytest.mark.slow
@pytest.mark.xdist_group("mjx")  # one worker: the session's MJX programs compile once, Warp's kernels build once
def test_warp_overflow_is_detected_and_reported_and_its_kernels_are_built_first(tiny_warp, monkeypatch):
    import warp

    from mtran_jax.sim import mjx as sim_mjx

    mjm, ep, pop = tiny_warp
    _, n = MjxBackend(mjm, ep, impl="warp", sizes=Sizes(1, 4)).evaluate_with_overflow(pop)
    assert int(n) == 8  # one contact per world: every individual lost contacts
    launched, real = set(), (warp.launch, warp.launch_tiled)

    def spy(i):
        def launch(kernel, *args, **kwargs):
            launched.add((kernel.module.name, int(kwargs.get("block_dim") or 0)))
            return real[i](kernel, *args, **kwargs)

        return launch

    monkeypatch.setattr(warp, "launch", spy(0))
    monkeypatch.setattr(warp, "launch_tiled", spy(1))
    _, n = MjxBackend(mjm, ep, impl="warp").evaluate_with_overflow(jax.tree.map(lambda x: x[:3], pop))
    assert int(n) == 0  # the sizes from the structure suffice
    # every MuJoCo Warp module the episode launched was built before its first step at each block size it
    # was launched with (a GPU builds one variant per size); MJX's own FFI module gets its kernels only then
    built = set(sim_mjx.BUILT[(sim_mjx.model_digest(mjm), "cpu", sim_mjx.warp_sizes(mjm))])  # this backend's
    assert ("mujoco.mjx.third_party.mujoco_warp._src.smooth", 0) in built
    assert any(dim for _, dim in launched)  # the sizes MuJoCo Warp asks are seen, not only the default
    assert {name for name, _ in launched - built} <= {"mujoco.mjx.warp.ffi"}, launched - built

    def broken(*args):
        raise RuntimeError("no dry run")

    monkeypatch.setattr(sim_mjx, "_launches", broken)  # a failing build leaves the modules to the lazy path
    assert sim_mjx.build_warp_kernels(mjm, jax.local_devices()[0], Sizes(2, 7)) == ()
    with pytest.raises(RuntimeError, match="no dry run"):  # a benchmark asks to see it
        sim_mjx.build_warp_kernels(mjm, jax.local_devices()[0], Sizes(2, 7), strict=True)
    line = callbacks.overflow_line(8, 3, Sizes(1, 4))
    assert "physics.contacts" in line and "\n" not in line


@pytest.mark.slow
@pytest.mark.xdist_group("mjx")  # one worker: the session's MJX programs compile once, Warp's kernels build once
def test_warp_evolution_reports_overflow_and_resumes(tmp_path, tiny_warp):
    cfg = settings.override(
        settings.defaults(), {"episode.seconds": 0.3, "ga.population": 8, "ga.generations": 2, "physics.contacts": 1}
    )
    lines = []
    res = runner.evolve("two_module", tmp_path / "r", cfg, backend="warp", outputs=False, log=lines.append)
    assert res.warnings and any("raise physics.contacts" in s for s in lines)
    assert all(h.get("overflow") == 8 for h in res.history[0])
    more = runner.evolve(resume=tmp_path / "r", generations=3, outputs=False)
    assert [h["generation"] for h in more.history[0]] == [1, 2, 3]
    assert more.history[0][:2] == res.history[0]  # the checkpointed generations are kept as they were


def test_backend_choice_and_determinism_policy():
    assert backends.pick("auto", gpu=False) == "cpu"
    assert backends.pick("auto", deterministic=True, gpu=True) == "mjx"
    assert backends.pick("auto", gpu=True) == ("warp" if backends.warp_available() else "mjx")
    assert backends.pick("mjx", deterministic=True) == "mjx"
    with pytest.raises(MtranError, match="not bitwise repeatable"):
        backends.pick("warp", deterministic=True)
    with pytest.raises(MtranError, match="not one of"):
        backends.pick("vortex")
    assert "warp" in settings.CHOICES["run.backend"]  # the CLI offers the same tuple


@pytest.mark.xdist_group("mjx")  # one worker: the session's MJX programs compile once, Warp's kernels build once
def test_mjx_record_matches_its_evaluation_and_compiles_once(two_module, mjx_backend, mjx_evaluate):
    morph, mjm, ep, cfg = two_module
    pop = genome.population(jax.random.PRNGKey(0), 8, morph.num, cfg)  # the suite's shared MJX shape
    batch = jax.device_get(mjx_evaluate(pop))
    g = jax.tree.map(lambda x: x[3], pop)
    m, traj = mjx_backend.record(g)
    _, run = mjx_backend._recorder
    m2, traj2 = mjx_backend.record(jax.tree.map(lambda x: x[5], pop))
    assert mjx_backend._recorder[1] is run and run._cache_size() == 1  # one compiled episode for every recording
    assert not np.array_equal(traj.qpos, traj2.qpos)
    np.testing.assert_allclose(float(m.fitness), float(batch.fitness[3]), rtol=1e-4, atol=1e-4)
    assert traj.angles.shape == (ep.n_ctrl, morph.num) and traj.com.shape == (ep.n_ctrl + 1, 3)


UNREAD = """
import jax
from mtran_jax import settings
from mtran_jax.cli.bench import setup
from mtran_jax.model import genome
from mtran_jax.sim.mjx import MjxBackend
cfg = settings.override(settings.defaults(), {"episode.seconds": 0.15})
morph, mjm, ep = setup("two_module", cfg)
MjxBackend(mjm, ep, impl="warp").evaluate(genome.population(jax.random.PRNGKey(0), 4, morph.num, cfg))
print("dispatched", flush=True)
"""


@pytest.mark.slow
def test_a_process_that_ends_with_a_warp_evaluation_in_flight_exits():
    """An evaluation dispatched and never read, then the end of the script: the process waits for it and
    exits (without the wait, XLA's teardown of its CPU client hangs for good)."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).parent.parent
    out = subprocess.run([sys.executable, "-c", UNREAD], capture_output=True, text=True, cwd=root, timeout=600)
    assert out.returncode == 0 and "dispatched" in out.stdout, out.stderr[-2000:]
