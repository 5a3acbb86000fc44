"""fitness.replicas: perturbed worlds applied alike by every backend, drawn from the run's key,
aggregated by the replica statistic; K = 1 is the unperturbed run; bad ranges refused."""

import json
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mtran_jax import settings
from mtran_jax.errors import MtranError
from mtran_jax.model import fitness, genome
from mtran_jax.robot import mjcf, morphology
from mtran_jax.run import runner
from mtran_jax.sim import backend, worlds


def _worlds(ep, nbody, n, **change):
    """``n`` copies of the identity world with ``change`` applied (numpy values)."""
    w = worlds.identity(ep.num, nbody)._replace(**{k: jnp.asarray(v) for k, v in change.items()})
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), w)


def test_identity_world_is_the_unperturbed_episode_bitwise_on_cpu(two_module):
    morph, mjm, ep, cfg = two_module
    pop = genome.population(jax.random.PRNGKey(0), 4, morph.num, cfg)
    cpu = backend.make("cpu", mjm, ep)
    plain, same = cpu.evaluate(pop), cpu.evaluate(pop, _worlds(ep, mjm.nbody, 4))
    cpu.close()
    for k in plain._fields:
        assert np.asarray(getattr(plain, k)).tobytes() == np.asarray(getattr(same, k)).tobytes(), k


def test_each_perturbation_acts_on_the_cpu_backend(two_module):
    """The push slides the structure; friction, mass, motor and the initial angles each change the
    episode."""
    morph, mjm, ep, cfg = two_module
    pop = genome.population(jax.random.PRNGKey(1), 1, morph.num, cfg)
    cpu = backend.make("cpu", mjm, ep)
    base = float(cpu.evaluate(pop).fitness[0])
    shove = dict(push=np.array([0.0, 15.0, 0.0], np.float32), push_from=np.int32(0), push_until=np.int32(20))
    pushed = cpu.evaluate(pop, _worlds(ep, mjm.nbody, 1, **shove))
    assert float(pushed.length[0]) > 0.05  # 15 N sideways for 0.3 s slides it (friction holds 7.8 N)
    changes = {
        "friction": np.float32(0.3),
        "mass": np.full(mjm.nbody, 1.3, np.float32),
        "stall": np.float32(0.7),
        "speed": np.float32(1.4),
        "angles": np.full(ep.num, 0.05, np.float32),
    }
    for name, value in changes.items():
        f = float(cpu.evaluate(pop, _worlds(ep, mjm.nbody, 1, **{name: value})).fitness[0])
        assert f != base, name
    cpu.close()


@pytest.mark.slow
@pytest.mark.xdist_group("mjx")  # one worker: the session's MJX programs compile once, Warp's kernels build once
def test_mjx_applies_the_same_worlds_as_the_cpu_backend(two_module, mjx_backend):
    """Identity worlds = unperturbed on mjx within rounding (the model fields vary over the batch, so
    XLA's batched arithmetic may round otherwise); each perturbation alone moves mjx as it moves the
    cpu backend (float32 against float64: within 1e-4). Initial angles are kept small here: larger ones
    start blocks in the ground, where the backends' solvers part by about 1% (docs/design.md)."""
    morph, mjm, ep, cfg = two_module
    pop = genome.population(jax.random.PRNGKey(0), 8, morph.num, cfg)  # the suite's shared MJX shape
    one = jax.tree.map(lambda x: jnp.broadcast_to(x[2], x.shape), pop)  # one genome that moves, 8 times
    each = [
        {},
        {"friction": np.float32(0.8)},
        {"mass": np.linspace(0.95, 1.05, mjm.nbody).astype(np.float32)},
        {"stall": np.float32(0.9)},
        {"speed": np.float32(1.1)},
        {"angles": np.linspace(-0.003, 0.003, ep.num).astype(np.float32)},
        {"push": np.array([0.0, 2.0, 0.0], np.float32), "push_from": np.int32(10), "push_until": np.int32(23)},
        {"friction": np.float32(1.2), "stall": np.float32(1.1), "speed": np.float32(0.9)},
    ]
    w = jax.tree.map(lambda *xs: jnp.stack(xs), *[_worlds(ep, mjm.nbody, 1, **c) for c in each])
    w = jax.tree.map(lambda x: x[:, 0], w)
    plain = jax.device_get(mjx_backend.evaluate(pop))
    same = jax.device_get(mjx_backend.evaluate(pop, _worlds(ep, mjm.nbody, 8)))
    # XLA's rounding differs between hosts: a fitness near zero may move by some 1e-6, too much for rtol alone
    np.testing.assert_allclose(same.fitness, plain.fitness, rtol=1e-5, atol=1e-4)
    got = jax.device_get(mjx_backend.evaluate(one, w))
    cpu = backend.make("cpu", mjm, ep)
    ref = cpu.evaluate(one, w)
    cpu.close()
    assert len(set(np.round(ref.length, 6))) == len(each)  # every world is another episode
    np.testing.assert_allclose(got.length, ref.length, rtol=1e-4)
    np.testing.assert_allclose(got.loss, ref.loss, rtol=1e-4)


def test_worlds_come_from_the_key_within_the_ranges():
    r = worlds.Ranges(np.deg2rad(3.0), 0.2, 0.05, 0.1, 0.1, 10.0, 13)
    a = worlds.for_generation(jax.random.PRNGKey(3), r, 64, 4, 5, 100)
    b = worlds.for_generation(jax.random.PRNGKey(3), r, 64, 4, 5, 100)
    c = worlds.for_generation(jax.random.PRNGKey(4), r, 64, 4, 5, 100)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a.friction, c.friction)
    assert np.all(np.abs(a.angles) <= np.deg2rad(3.0)) and np.all(np.abs(a.friction - 1) <= 0.2)
    assert np.all(np.abs(a.mass[:, 1:] - 1) <= 0.05) and np.all(a.mass[:, 0] == 1)
    assert np.all(np.abs(np.abs(a.push[:, 1]) - 10.0) < 1e-6) and set(np.sign(a.push[:, 1])) == {-1.0, 1.0}
    assert np.all(a.push_until - a.push_from == 13) and np.all(a.push_from >= 0) and np.all(a.push_until <= 100)


def test_a_push_by_acceleration_is_the_mass_times_it_whatever_the_structure():
    t = settings.override(settings.defaults(), ["perturb.push_force=0", "perturb.push_accel=2.5"])
    fixed = settings.override(settings.defaults(), ["perturb.push_force=6"])
    for name, mass in (("single", 0.4), ("wheel", 2.4)):  # the modules' masses: 0.15 + 0.15 + 0.1 kg
        mjm = mjcf.build_model(morphology.load(name), t)
        assert worlds.structure_mass(mjm) == pytest.approx(mass) and np.sum(mjm.body_mass) == pytest.approx(mass)
    r = worlds.ranges(t.perturb, 0.015, 2.4)
    assert r.push_force == pytest.approx(6.0) and r._replace(push_force=6.0) == worlds.ranges(fixed.perturb, 0.015, 2.4)
    assert worlds.ranges(t.perturb, 0.015, 0.4).push_force == pytest.approx(1.0)  # one module: 1 N, not 6
    assert worlds.ranges(fixed.perturb, 0.015, 0.4).push_force == 6.0  # a force is a force whatever the mass
    a = worlds.for_generation(jax.random.PRNGKey(3), worlds.ranges(t.perturb, 0.015, 0.4), 8, 4, 5, 100)
    assert np.allclose(np.abs(a.push[:, 1]), 1.0) and not np.any(a.push[:, [0, 2]])


def test_aggregate_mean_fails_on_any_failed_world_and_quantiles_take_one_world():
    f = jnp.array([[1.0, 2.0, 3.0, 4.0], [1.0, fitness.WORST, 3.0, 4.0]])
    valid = f > fitness.WORST
    speed = jnp.where(valid, f / 10, jnp.nan)
    m = fitness.Metrics(f, speed, speed, speed, speed, speed, valid)
    mean = worlds.aggregate(m, "mean")
    assert float(mean.fitness[0]) == 2.5 and float(mean.fitness[1]) == fitness.WORST and not bool(mean.valid[1])
    q = worlds.aggregate(m, "q50")  # position 0.5 * (4 - 1) rounded down: the second lowest
    assert q.fitness.tolist() == [2.0, 1.0] and q.valid.tolist() == [True, True]
    np.testing.assert_allclose(q.speed, [0.25, 8 / 30], rtol=1e-6)  # means over the valid worlds
    low = worlds.aggregate(m, "min")
    assert float(low.fitness[1]) == fitness.WORST and not bool(low.valid[1])


def _run(tmp, name, generations, more=(), resume=False):
    cfg = settings.override(
        settings.defaults(),
        ["episode.seconds=0.3", "ga.population=6", f"ga.generations={generations}", *more],
    )
    out = tmp / name
    if resume:
        runner.evolve(resume=out, cfg=cfg, outputs=False)
    else:
        runner.evolve("two_module", out, cfg, backend="cpu", outputs=False)
    return [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]


def test_one_replica_is_the_plain_run_and_replicas_resume_exactly(tmp_path, two_module):
    morph, mjm, ep, cfg = two_module  # K = 1 is no replica plan: every backend runs its plain episode
    assert worlds.replicas(settings.override(cfg, {"fitness.replicas": 1}), mjm, ep) is None
    assert worlds.replicas(settings.override(cfg, {"fitness.replicas": 2}), mjm, ep).count == 2
    plain = _run(tmp_path, "plain", 2)
    one = _run(tmp_path, "one", 2, ["fitness.replicas=1"])
    key = lambda rows: [(r["best"], r["mean"], r["std"]) for r in rows]  # noqa: E731
    assert key(plain) == key(one)
    rep = ["fitness.replicas=3", "fitness.replica_stat=q25"]
    whole = _run(tmp_path, "whole", 3, rep)
    _run(tmp_path, "cut", 2, rep)
    resumed = _run(tmp_path, "cut", 3, rep, resume=True)
    assert key(whole) == key(resumed)
    assert key(whole)[:2] != key(plain)


def test_a_push_by_acceleration_runs_and_judges_as_the_force_it_makes(tmp_path, two_module):
    from mtran_jax.analysis import robustness

    morph, mjm, ep, cfg = two_module
    by_accel = ["fitness.replicas=2", "perturb.push_force=0", "perturb.push_accel=5"]
    by_force = ["fitness.replicas=2", "perturb.push_force=4"]  # 0.8 kg x 5 m/s^2
    key = lambda rows: [(r["best"], r["mean"], r["std"]) for r in rows]  # noqa: E731
    assert key(_run(tmp_path, "accel", 2, by_accel)) == key(_run(tmp_path, "force", 2, by_force))
    pop = genome.population(jax.random.PRNGKey(5), 1, morph.num, cfg)
    few = ["robustness.worlds=6", "robustness.chaos=0"]
    cpu = backend.make("cpu", mjm, ep)
    judge = lambda pairs: robustness.judge(cpu, pop, [0], settings.override(cfg, pairs + few), mjm, ep)[0]  # noqa: E731
    try:
        recs, unpushed = [judge(by_accel), judge(by_force)], judge(["perturb.push_force=0"])
    finally:
        cpu.close()
    strip = [{k: v for k, v in r.items() if k != "seconds"} for r in recs]
    assert strip[0] == strip[1] and strip[0]["worlds"] == 6  # the fresh worlds pushed alike
    assert unpushed["median"] != strip[0]["median"]  # and the push is felt


@pytest.mark.parametrize(
    "pair, said",
    [
        ("fitness.replicas=0", "setting fitness.replicas: must be in [1, 1024]"),
        ("fitness.replica_stat=q30", "setting fitness.replica_stat: 'q30' is not one of mean, min"),
        ("perturb.friction=1.5", "setting perturb.friction: must be in [0, 1)"),
        ("perturb.push_force=-1", "setting perturb.push_force: must be in [0, 1000] N"),
        ("perturb.push_accel=-1", "setting perturb.push_accel: must be in [0, 100] m/s^2"),
        ("perturb.push_accel=2.8", "setting perturb.push_accel: set perturb.push_force=0 with it"),
        ("perturb.push_seconds=99 fitness.replicas=2", "setting perturb.push_seconds: must be at most episode.seconds"),
        ("perturb.joint_deg=nan", "setting perturb.joint_deg: must be a finite number"),
    ],
)
def test_bad_replica_settings_are_refused_in_one_line(pair, said):
    settings.override(settings.defaults(), ["perturb.push_seconds=99"])  # without replicas: no push to time
    with pytest.raises(MtranError) as e:
        settings.override(settings.defaults(), pair.split())
    assert str(e.value).startswith(said) and "\n" not in str(e.value)


def test_a_robustness_record_is_the_same_for_the_same_gait_and_draws_worlds_no_run_draws(two_module):
    from mtran_jax.analysis import robustness

    morph, mjm, ep, cfg = two_module
    pop = genome.population(jax.random.PRNGKey(5), 2, morph.num, cfg)
    cpu = backend.make("cpu", mjm, ep)
    try:
        first = robustness.judge(cpu, pop, [3, 4], cfg, mjm, ep)
        again = robustness.judge(cpu, pop, [3, 4], cfg, mjm, ep)
        plain = cpu.evaluate(pop)
    finally:
        cpu.close()
    strip = lambda recs: [{k: v for k, v in r.items() if k != "seconds"} for r in recs]  # noqa: E731
    assert strip(first) == strip(again)  # cpu: bitwise the same record
    for r, rec in enumerate(first):
        assert rec["nominal"] == float(plain.fitness[r]) and rec["worlds"] == 16 and rec["chaos"]["draws"] == 4
        assert rec["q10"] <= rec["median"] <= rec["q90"]
        assert rec["share"] == (rec["median"] / rec["nominal"] if rec["nominal"] > 0 else None)
        iv = rec["median_interval"]  # 16 worlds: the 4th lowest to the 4th highest
        assert iv["low"] <= rec["median"] <= iv["high"] and iv["coverage"] == 0.9787
    _, w = robustness.batch(pop, [3, 4], cfg, mjm.nbody, ep.n_ctrl, worlds.structure_mass(mjm))
    assert w.friction.shape == (2, 1 + 16 + 4) and float(w.friction[0, 0]) == 1.0 and float(w.friction[0, -1]) == 1.0
    r = worlds.ranges(cfg.perturb, ep.control_dt, worlds.structure_mass(mjm))
    for seed in (3, 4):  # a run's replica worlds start from PRNGKey(seed): none of them is a probe's world
        ran = worlds.for_generation(jax.random.PRNGKey(seed), r, 16, ep.num, mjm.nbody, ep.n_ctrl)
        probe = np.asarray(w.friction[seed - 3, 1:17])
        assert not np.isin(probe, np.asarray(ran.friction)).any()


def test_the_median_interval_takes_the_order_statistics_that_cover_the_median_95_percent_of_draws():
    from mtran_jax.analysis import robustness

    rng = np.random.default_rng(0)
    w = rng.permutation(np.arange(16.0))
    assert robustness.median_interval(w) == {"low": 3.0, "high": 12.0, "coverage": 0.9787}
    assert robustness.median_interval(np.arange(5.0)) is None  # 5 worlds: even min-max covers only 94%
    assert robustness.median_interval(np.arange(6.0))["coverage"] == 0.9688
    # drawn 4,000 times, 16 worlds of a skewed distribution: the interval holds its median at least 95% of draws
    draws = rng.exponential(size=(4000, 16))
    ivs = [robustness.median_interval(d) for d in draws]
    held = np.mean([iv["low"] <= np.log(2) <= iv["high"] for iv in ivs])
    assert 0.965 <= held <= 0.99, held
    rec = robustness.record(np.r_[20.0, np.arange(16.0)], 16, 0, 1e-6, "cpu", 0.1)
    assert "(38% of nominal 20, 98% interval 15-60%; q10" in robustness.line(rec)
    from mtran_jax.model.fitness import WORST

    failed = robustness.record(np.r_[20.0, np.full(5, WORST), np.arange(11.0)], 16, 0, 1e-6, "cpu", 0.1)
    assert failed["failed"] == 5 and "98% interval a failed world to 35%; q10" in robustness.line(failed)


def test_the_chaos_probe_moves_only_the_initial_states_within_its_scale(two_module):
    from mtran_jax.analysis import robustness

    morph, mjm, ep, cfg = two_module
    pop = genome.population(jax.random.PRNGKey(5), 1, morph.num, cfg)
    g, _ = robustness.batch(pop, [0], cfg, mjm.nbody, ep.n_ctrl, 0.8)
    init, base = np.asarray(g.init[0], np.float64), np.asarray(pop.init[0], np.float64)
    assert (np.asarray(g.weights[0]) == np.asarray(pop.weights[0])).all() and (init[:17] == base).all()
    moved = np.abs(init[17:] - base) / np.maximum(np.abs(base), 1e-30)
    assert moved.max() <= 1e-6 + 2**-23 and (init[17:] != base).any()  # the scale, to float32 rounding


@pytest.mark.parametrize(
    "pair, said",
    [("robustness.worlds=-1", "must be in [0, 1024]"), ("robustness.chaos_scale=0", "must be in (0, 0.01]")],
)
def test_bad_robustness_settings_are_refused_in_one_line(pair, said):
    with pytest.raises(MtranError, match=re.escape(f"setting {pair.split('=')[0]}: {said}")):
        settings.override(settings.defaults(), [pair])
