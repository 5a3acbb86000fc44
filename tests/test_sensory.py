"""CPGs that feel their block (``sensory.inputs``, ours): off and zero weights are the paper's CPG bitwise,
the readings are what an accelerometer and a rate gyro in the block would give, the feedback has the sign of
its weight, all backends agree, a sensory run resumes exactly, bad input is one line."""

from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mtran_jax import MtranError, evolve, settings
from mtran_jax.cli import fidelity
from mtran_jax.model import cpg, episode, genome
from mtran_jax.optim import ga, optimizers
from mtran_jax.robot import mjcf, morphology
from mtran_jax.sim import backend, simulate

ROOT = Path(__file__).parent.parent


def _built(morph, cfg):
    mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
    return mjm, episode.make_episode(mjm, morph, cfg)


def _fields(m):
    return [np.asarray(getattr(m, k)).tobytes() for k in m._fields]


def test_off_and_zero_sensor_weights_are_the_papers_cpg_bitwise():
    """The committed four-legged gait (3 s): the paper's model, the sensory model with a genome that has no
    sensor weights, one whose sensor weights are all 0, and random sensor weights under zero gains give the
    same metrics, bit for bit (cpu)."""
    morph, doc, g = fidelity.load_genomes(ROOT / "mtran_jax/gaits/four_legged_best.json", top=1)
    plain = settings.override(settings.load(saved=doc["settings"]), {"episode.seconds": 3.0})
    on = settings.override(plain, {"sensory.inputs": "attitude_gyro"})
    deaf = settings.override(on, {"sensory.attitude_gain": 0.0, "sensory.gyro_gain": 0.0})
    zeros = g._replace(sensor=jnp.zeros((1, morph.num, genome.signals(on)), jnp.int8))
    drawn = g._replace(sensor=jax.random.randint(jax.random.PRNGKey(5), zeros.sensor.shape, -1, 2).astype(jnp.int8))
    out = []
    for cfg, gs in ((plain, g), (on, g), (on, zeros), (deaf, drawn), (on, drawn)):
        sim = backend.make("cpu", *_built(morph, cfg))
        out.append(_fields(sim.evaluate(gs)))
        sim.close()
    assert out[0] == out[1] == out[2] == out[3] and out[4] != out[0]  # felt with its gains, it walks otherwise
    mjm, ep = _built(morph, on)
    one, traj = simulate.run(mjm, ep, jax.tree.map(lambda x: x[0], zeros))
    assert _fields(jax.tree.map(lambda x: np.asarray(x)[None], one)) == out[0]
    assert traj.signals.shape == (ep.n_ctrl, morph.num, 6)


def test_the_readings_are_the_blocks_up_direction_and_rate_and_the_feedback_has_its_weights_sign():
    """A tilted, turning two-module robot: each CPG's attitude reading is the world's up axis in its block's
    frame (R^T z), its gyro the block's angular velocity in that frame (R^T omega); a +1 sensor weight adds
    gain * reading to f1 (and so to du1 / tau), a -1 weight subtracts it."""
    morph = morphology.load("two_module")
    cfg = settings.override(settings.defaults(), {"sensory.inputs": "attitude_gyro"})
    mjm, ep = _built(morph, cfg)
    d = mujoco.MjData(mjm)
    mujoco.mj_resetDataKeyframe(mjm, d, mjm.key("init").id)
    tilt = np.zeros(4)
    mujoco.mju_axisAngle2Quat(tilt, np.array([1.0, 0.3, 0.0]) / np.hypot(1, 0.3), 0.4)
    mujoco.mju_mulQuat(d.qpos[3:7], tilt, d.qpos[3:7].copy())
    d.qvel[3:6] = [0.7, -1.1, 0.4]  # the root's angular velocity, in its frame
    mujoco.mj_forward(mjm, d)
    sensed = episode.sensing(ep, d.qpos[ep.qadr], d.sensordata, np)
    blocks = [f"{m.name}_{h}" for m in morph.modules for h in ("active", "passive")]
    for i, b in enumerate(blocks):
        R = d.xmat[mjm.body(b).id].reshape(3, 3)
        omega = np.zeros(6)
        mujoco.mj_objectVelocity(mjm, d, mujoco.mjtObj.mjOBJ_BODY, mjm.body(b).id, omega, 1)  # in its frame
        np.testing.assert_allclose(sensed.signals[i, :3], R.T @ [0, 0, 1], atol=1e-6)
        np.testing.assert_allclose(sensed.signals[i, 3:], omega[:3], atol=1e-5)
    assert np.abs(sensed.signals[:, :3]).max() < 0.999  # tilted: no block is level
    gain = jnp.asarray(ep.sense_gain)
    for sign in (1, -1):
        w = jnp.zeros((morph.num, 6), jnp.int8).at[1, 1].set(sign).at[2, 4].set(sign)
        extra = np.asarray(cpg.body_feedback(gain, w, jnp.asarray(sensed.signals)))
        want = sign * np.array([0, 4.0 * sensed.signals[1, 1], 0.5 * sensed.signals[2, 4], 0])
        np.testing.assert_allclose(extra, want, rtol=1e-6)
        state = jnp.asarray(np.tile([0.5, 0.2, -0.3, 0.1], (morph.num, 1)), jnp.float32)
        p, f1 = ep.cpg, cpg.feedback(ep.cpg, jnp.asarray(sensed.angles), jnp.asarray(ep.nominal))
        wts = jnp.zeros((morph.num, morph.num))
        moved = cpg.derivative(p, state, wts, f1 + extra) - cpg.derivative(p, state, wts, f1)
        np.testing.assert_allclose(moved[:, 0], extra / p.tau, rtol=1e-4, atol=1e-4)  # eq (1): + f1 / tau
        np.testing.assert_allclose(moved[:, 2], -extra / p.tau, rtol=1e-4, atol=1e-4)  # eq (2): f2 = -f1


def test_the_sensor_weights_evolve_as_ternary_genes_and_leave_the_papers_draws_alone():
    morph = morphology.load("two_module")
    off = settings.override(settings.defaults(), {"ga.population": 12})
    on = settings.override(off, {"sensory.inputs": "attitude"})
    p_off, p_on = (genome.population(jax.random.PRNGKey(3), 12, morph.num, c) for c in (off, on))
    assert p_off.sensor is None and p_on.sensor.shape == (12, morph.num, 3)
    np.testing.assert_array_equal(p_off.weights, p_on.weights)
    np.testing.assert_array_equal(p_off.init, p_on.init)
    opt = optimizers.make("ga", on, morph)
    state = opt.init(jax.random.PRNGKey(0))
    pop = opt.ask(state)
    for _ in range(3):
        state = opt.tell(state, pop, jnp.arange(12.0))
        pop = opt.ask(state)
    assert pop.sensor.dtype == jnp.int8 and set(np.unique(pop.sensor)) <= {-1, 0, 1}
    assert len({np.asarray(s).tobytes() for s in pop.sensor}) > 1  # crossover and mutation reach them
    assert ga.make_config(on, genome.allowed(morph.num)).n_signals == 3
    zero = settings.override(on, {"sensory.start": "zero"})  # the paper's CPG at first, feedback by mutation
    opt = optimizers.make("ga", zero, morph)
    state = opt.init(jax.random.PRNGKey(0))
    first = opt.ask(state)
    assert not np.any(first.sensor) and np.array_equal(first.weights, opt.ask(opt.init(jax.random.PRNGKey(0))).weights)
    np.testing.assert_array_equal(genome.population(jax.random.PRNGKey(3), 12, morph.num, zero).init, p_on.init)
    for _ in range(3):
        state = opt.tell(state, first, jnp.arange(12.0))
        first = opt.ask(state)
    assert np.any(first.sensor)


@pytest.mark.slow
@pytest.mark.xdist_group("mjx")  # one worker: the session's MJX programs compile once, Warp's kernels build once
def test_all_backends_agree_on_a_short_sensory_episode():
    """cpu (MuJoCo C), mjx and warp (on the CPU) on the same sensory genomes, within the plain episode's
    tolerances (test_backends)."""
    morph = morphology.load("two_module")
    cfg = settings.override(settings.defaults(), {"episode.seconds": 0.6, "sensory.inputs": "attitude_gyro"})
    mjm, ep = _built(morph, cfg)
    pop = genome.population(jax.random.PRNGKey(1), 4, morph.num, cfg)
    out = {}
    for name in ("cpu", "mjx", "warp"):
        b = backend.make(name, mjm, ep)
        out[name] = jax.device_get(b.evaluate(pop))
        b.close()
    assert all(bool(np.all(m.valid)) for m in out.values())
    c, j, w = (np.asarray(out[n].fitness) for n in ("cpu", "mjx", "warp"))
    np.testing.assert_allclose(j, c, atol=5e-3)
    np.testing.assert_allclose(w, c, atol=0.1)
    plain = settings.override(cfg, {"sensory.inputs": "none"})
    sim = backend.make("cpu", *_built(morph, plain))
    felt = np.asarray(sim.evaluate(pop._replace(sensor=None)).fitness)
    sim.close()
    assert np.abs(felt - c).max() > 1e-3  # the feedback changes the gaits


@pytest.mark.slow
def test_a_sensory_run_resumes_to_the_uninterrupted_result(tmp_path):
    pairs = {"episode.seconds": 0.6, "ga.population": 8, "ga.stop_tolerance": 0.0, "sensory.inputs": "attitude"}
    cfg = settings.override(settings.defaults(), pairs | {"ga.generations": 4})
    full = evolve("two_module", tmp_path / "full", cfg, backend="cpu", outputs=False)
    evolve("two_module", tmp_path / "part", settings.override(cfg, {"ga.generations": 2}), backend="cpu", outputs=False)
    resumed = evolve(resume=tmp_path / "part", generations=4, outputs=False)
    strip = lambda h: [[{k: v for k, v in r.items() if k != "seconds"} for r in run] for run in h]  # noqa: E731
    assert strip(resumed.history) == strip(full.history)
    a, b = resumed.best[0]["genome"], full.best[0]["genome"]
    assert a.sensor is not None
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_bad_sensory_input_is_one_line():
    base = settings.defaults()
    with pytest.raises(MtranError, match=r"sensory.inputs: 'tilt' is not one of none, attitude, gyro"):
        settings.override(base, {"sensory.inputs": "tilt"})
    with pytest.raises(MtranError, match="sensory.gyro_gain: must not be negative"):
        settings.override(base, {"sensory.gyro_gain": -1})
    on = settings.override(base, {"sensory.inputs": "gyro", "es.population": 9})
    with pytest.raises(MtranError, match="the es optimizer evolves no sensor weights"):
        optimizers.make("es", on, morphology.load("two_module"))
    g = genome.population(jax.random.PRNGKey(0), 1, 4, on)
    doc = genome.to_json(jax.tree.map(lambda x: x[0], g))
    assert len(doc["sensor"][0]) == 3 and genome.from_json(doc, 4).sensor.shape == (4, 3)
    with pytest.raises(MtranError, match="sensor weights for 3 body signals, but the settings have sensory.inputs=no"):
        genome.check_signals(genome.from_json(doc, 4), 0)
    morph = morphology.load("two_module")
    with pytest.raises(MtranError, match="sensor weights for 3 body signals"):  # any replay, not only simulate's
        fidelity.evaluate(morph, settings.override(base, {"episode.seconds": 0.15}), g)
    for bad, why in (([[2, 0, 0]] * 4, r"sensor\[0\]\[0\] = 2: must be -1, 0 or 1"), ([[0, 0]] * 4, "sensor shape")):
        with pytest.raises(MtranError, match=why):
            genome.from_json(doc | {"sensor": bad}, 4)
    with pytest.raises(MtranError, match=r"sensor\[1\]\[2\] = True: not a JSON number"):
        genome.from_json(doc | {"sensor": [[0, 0, 0], [0, 0, True]] * 2}, 4)


REPLAY = """
import json, sys
from mtran_jax import settings
from mtran_jax.cli import fidelity
from mtran_jax.model import episode
from mtran_jax.robot import mjcf
from mtran_jax.sim import simulate
out = []
for path in sys.argv[1:]:
    morph, doc, g = fidelity.load_best(path)
    cfg = settings.load(saved=doc["settings"])
    mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
    out.append(float(simulate.run(mjm, episode.make_episode(mjm, morph, cfg), g)[0].fitness))
print(json.dumps(out))
"""


def test_every_shipped_best_gait_has_its_robustness_record_and_the_robust_wheels_replay_it():
    import json
    import os
    import subprocess
    import sys

    for path in sorted((ROOT / "mtran_jax/gaits").glob("*_best.json")):
        rec = fidelity.load_best(path)[1]["robustness"]
        assert rec["worlds"] == 16 and rec["backend"] == "cpu" and 0 < rec["share"], path.name
    wheels = {
        "wheel_robust_best": (8, "none"),
        "wheel_sensory_paper_best": (8, "attitude"),
        "wheel_robust_preset_best": (8, "attitude"),
        "wheel_sensory_best": (1, "attitude"),
    }
    paths = [str(ROOT / f"mtran_jax/gaits/{name}.json") for name in wheels]
    # replayed as a user's process replays them: the XLA flags mtran sets, not the suite's unoptimised ones
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    p = subprocess.run([sys.executable, "-c", REPLAY, *paths], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    replayed = json.loads(p.stdout.strip().splitlines()[-1])
    for (name, (replicas, inputs)), fitness in zip(wheels.items(), replayed, strict=True):
        _, doc, _ = fidelity.load_best(ROOT / f"mtran_jax/gaits/{name}.json")
        cfg = settings.load(saved=doc["settings"])
        # the robust wheel evolved over 8 worlds (its record's nominal is the plain episode); the sensory
        # one feels its blocks, and its unperturbed episode is the one it evolved by
        assert (cfg["fitness"]["replicas"], cfg["sensory"]["inputs"]) == (replicas, inputs)
        assert fitness == doc["robustness"]["nominal"], name
    _, doc, _ = fidelity.load_best(ROOT / "mtran_jax/gaits/wheel_sensory_best.json")  # K = 1: evolved unperturbed
    assert doc["robustness"]["nominal"] == doc["fitness"] and doc["robustness"]["chaos"]["spread"] < 1e-3
