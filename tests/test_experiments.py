import json
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end to end: pytest -m "not slow" leaves these out

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
GAITS = Path(__file__).resolve().parents[1] / "mtran_jax" / "gaits"


def strict(text: str):
    """JSON as any reader takes it: no NaN or Infinity (a term no valid gait had is null)."""
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in an experiment's JSON"))


def test_basic_cpg_runs_and_writes_its_figure_and_table(tmp_path):
    from experiments import basic_cpg

    basic_cpg.main(["--out", str(tmp_path), "--seconds", "2"])
    d = strict((tmp_path / "basic_cpg.json").read_text())
    assert [r["case"] for r in d["rows"]] == ["stand-alone", "Case I", "Case II", "Case III"]
    assert (tmp_path / "fig5_basic_cpg.png").stat().st_size > 1000


def test_gait_analysis_runs_on_a_short_episode(tmp_path):
    from experiments import gait_analysis

    best = GAITS / "four_legged_best.json"
    gait_analysis.main(["--best", str(best), "--out", str(tmp_path), "--seconds", "1.5"])
    d = strict((tmp_path / "gait_analysis.json").read_text())
    assert len(d["terrains"]) == 12 and {"network", "disturbance", "legs_phase_rad"} <= set(d)
    assert (tmp_path / "fig9_fig11.png").exists() and (tmp_path / "fig12_disturbance.png").exists()


def test_fig8_tables_runs_at_a_tiny_size(tmp_path):
    from experiments import fig8_tables

    fig8_tables.main(
        [
            "--out",
            str(tmp_path),
            "--configs",
            "thread",
            "--seeds",
            "0-1",
            "--population",
            "6",
            "--generations",
            "2",
            "--seconds",
            "0.45",
            "--backend",
            "cpu",
        ]
    )
    d = strict((tmp_path / "fig8_tables.json").read_text())
    assert d["rows"][0]["config"] == "thread" and (tmp_path / "fig8_fitness.png").exists()
    best = strict((tmp_path / "thread" / "best.json").read_text())
    row = d["rows"][0]
    assert len(row["seed_speed_cm_s"]) == 2 and max(row["seed_best_fitness"]) == row["best"]["fitness"]
    assert row["best"]["genome"] == best["genome"]  # each row carries its best gait, replayable alone
    assert best["settings"]["episode"]["seconds"] == 0.45  # replays run under the run's own settings


def test_motor_calibration_runs_at_a_tiny_size(tmp_path):
    from experiments import motor_calibration

    doc = motor_calibration.main(
        [
            "--out",
            str(tmp_path),
            "--configs",
            "thread",
            "--variants",
            "table_iii",
            "w0_pi",
            "--seeds",
            "0",
            "--population",
            "6",
            "--generations",
            "2",
            "--seconds",
            "0.45",
        ]
    )
    assert [r["variant"] for r in doc["rows"]] == ["table_iii", "w0_pi"]
    assert (tmp_path / "motor_calibration.md").read_text().count("thread") == 2


def test_snapshots_runs_on_a_short_episode(tmp_path):
    from experiments import snapshots

    best = GAITS / "four_legged_best.json"
    doc = snapshots.main(["--best", str(best), "--seconds", "3", "--frames", "2", "--out", str(tmp_path)])
    r = doc["rows"][0]
    assert r["configuration"] == "four_legged" and 1 <= r["mean_bodies_on_floor"] <= r["bodies"] == 27
    assert len(r["frame_times_s"]) == 2 and r["frequency_hz"] > 0


def test_playback_reproduces_the_recorded_trajectory_on_its_ground():
    """§IV-C: joint angles recorded every 15 ms, replayed by the position servo, same ground."""
    import numpy as np

    from mtran_jax import settings
    from mtran_jax.model import episode, genome
    from mtran_jax.robot import mjcf, morphology
    from mtran_jax.sim import simulate

    best = json.loads((GAITS / "four_legged_best.json").read_text())
    cfg = settings.override(settings.defaults(), {"episode.seconds": 4.0})
    morph = morphology.load("four_legged")
    m = mjcf.build_model(morph, cfg)
    ep = episode.make_episode(m, morph, cfg)
    _, cpg_run = simulate.run(m, ep, genome.from_json(best["genome"], morph.num))
    _, replay = simulate.run(m, ep, playback=cpg_run.angles)
    # the servo follows one control step behind: 0.25 deg mean error measured (13.9 for a wrong sequence)
    assert np.degrees(np.abs(replay.angles[11:] - cpg_run.angles[10:-1])).mean() < 1.0
    d_cpg = np.linalg.norm(cpg_run.com[-1, :2] - cpg_run.com[0, :2])
    d_rep = np.linalg.norm(replay.com[-1, :2] - replay.com[0, :2])
    assert abs(d_rep - d_cpg) < 0.1 * d_cpg  # 3.4% measured


def test_network_variants_runs_at_a_tiny_size(tmp_path):
    from experiments import network_variants

    network_variants.main(
        [
            "--out",
            str(tmp_path),
            "--seeds",
            "0",
            "--population",
            "6",
            "--generations",
            "1",
            "--seconds",
            "0.3",
            "--backend",
            "cpu",
        ]
    )
    d = strict((tmp_path / "network_variants.json").read_text())
    assert [r["variant"].split()[0] for r in d["rows"]] == ["global", "symmetric", "local"]


def test_optimizers_compares_at_one_budget_and_resumes_its_folders(tmp_path):
    from experiments import optimizers

    args = ["--out", str(tmp_path), "--config", "two_module", "--seeds", "0-1", "--population", "5"]
    args += ["--generations", "2", "--seconds", "0.3", "--optimizers", "ga", "es", "evosax:SNES"]
    d = optimizers.main(args)
    assert [r["optimizer"] for r in d["rows"]] == ["ga", "es", "evosax:SNES"]
    assert [r["evaluations_per_generation"] for r in d["rows"]] == [5, 5, 5] and (tmp_path / "optimizers.png").exists()
    assert all(r["generations"] == [2, 2] and len(r["best_fitness"]) == 2 for r in d["rows"])
    again = optimizers.main(args)  # the finished folders are read back, not run again
    assert [r["best_fitness"] for r in again["rows"]] == [r["best_fitness"] for r in d["rows"]]
    assert strict((tmp_path / "optimizers.json").read_text())["rows"][2]["median"] == d["rows"][2]["median"]


def test_robustness_judges_a_gait_and_stores_its_record(tmp_path):
    import shutil

    from experiments import robustness

    best = tmp_path / "best.json"
    shutil.copy(GAITS / "thread_calibrated_best.json", best)
    doc = strict(best.read_text())
    doc["settings"]["episode"]["seconds"] = 1.0  # short episodes: what is judged is the gait's own run
    doc["settings"]["robustness"] = {"worlds": 3, "chaos": 2}
    best.write_text(json.dumps(doc))
    rows = robustness.main([str(best), "--out", str(tmp_path / "t.json"), "--write"])
    rec = strict(best.read_text())["robustness"]
    assert rec["worlds"] == 3 and rec["chaos"]["draws"] == 2 and rec["median"] == rows[0]["median"]
    assert strict((tmp_path / "t.json").read_text())["rows"][0]["nominal"] == rec["nominal"]


def test_connection_force_runs_on_a_short_episode(tmp_path):
    from experiments import connection_force

    best = GAITS / "wheel_calibrated_best.json"
    connection_force.main(["--best", str(best), "--out", str(tmp_path), "--seconds", "1.0", "--terrains", "normal"])
    rows = strict((tmp_path / "connection_force.json").read_text())["rows"]
    assert [r["controller"] for r in rows] == ["cpg", "playback"]
    assert all(0 < r["max_connection_force_N"] < 1000 for r in rows)  # the weld and sensors report real forces


def test_terrains_runs_on_a_short_episode(tmp_path):
    from experiments import terrains

    best = GAITS / "wheel_calibrated_best.json"
    terrains.main(["--best", str(best), "--settings", "calibrated", "--out", str(tmp_path), "--seconds", "1"])
    d = strict((tmp_path / "terrains.json").read_text())
    rows = d["gaits"][0]["rows"]
    assert [(r["terrain"], r["controller"]) for r in rows[:2]] == [("normal", "cpg"), ("normal", "playback")]
    assert len(rows) == 12 and all(r["amplitude_deg"] > 0 for r in rows)  # every run moves its widest joint
    assert rows[0]["failure"] is None and rows[0]["distance_m"] > 0.01  # the recorded CPG run itself is sound
    assert "| slippery |" in (tmp_path / "terrains.md").read_text()


def test_rhythm_windows_a_gait_on_flat_ground_and_a_slope(tmp_path):
    from experiments import rhythm

    best, again = str(GAITS / "wheel_calibrated_best.json"), tmp_path / "again.json"
    again.write_bytes((GAITS / "wheel_calibrated_best.json").read_bytes())
    terrains = ["--terrains", "slope_down", "slope_up", "downhill"]
    args = ["--best", best, str(again), "--labels", "a", "b", *terrains, "--seconds", "1.2"]
    doc = rhythm.main([*args, "--window", "0.3", "--out", str(tmp_path)])
    a, b = doc["gaits"]
    assert list(a["terrains"]) == ["normal", "slope_down", "slope_up", "downhill"] and a["terrains"] == b["terrains"]
    flat, slope = a["terrains"]["normal"], a["terrains"]["slope_down"]
    # downhill is the slope that falls along the gait's own flat-ground travel (the slopes rise along +x)
    down = a["terrains"]["downhill"]
    assert abs(flat["travel_x_m"]) > 0.01 and down["ground"] == ("slope_up" if flat["travel_x_m"] < 0 else "slope_down")
    assert {k: v for k, v in down.items() if k != "ground"} == {
        k: v for k, v in a["terrains"][down["ground"]].items() if k != "ground"
    }
    assert [rhythm.ground(t, x) for t, x in (("downhill", -1), ("downhill", 2), ("uphill", -1), ("uneven", -1))] == [
        "slope_up",
        "slope_down",
        "slope_down",
        "uneven",
    ]
    assert len(flat["amplitude_deg"]) == 4 and flat["t_s"][-1] == pytest.approx(1.2)
    assert len(flat["travel_m"]) == 4 and sum(flat["travel_m"]) >= flat["distance_m"] - 1e-9  # windows cover the run
    assert flat["amplitude_share"] == 1.0 and slope["amplitude_share"] > 0 and min(flat["amplitude_deg"]) > 0
    assert (tmp_path / "rhythm.png").stat().st_size > 10_000
    with pytest.raises(SystemExit):
        rhythm.main(["--best", best, str(again), "--labels", "one", "--out", str(tmp_path)])


def test_push_is_the_perturb_worlds_push_on_a_grid(tmp_path):
    import jax
    import jax.numpy as jnp
    import numpy as np

    from experiments import push
    from mtran_jax import settings
    from mtran_jax.analysis.playback import setup
    from mtran_jax.cli import fidelity
    from mtran_jax.sim import backend, simulate, worlds

    best = GAITS / "wheel_calibrated_best.json"
    _, doc, g = fidelity.load_best(best)
    _, mjm, ep = setup("wheel", 1.2, "normal", settings.load(saved=doc["settings"]))
    force = np.array([0.0, -20.0, 0.0])
    shoved, _ = simulate.run(mjm, ep, g, push=push.shove(worlds.root_body(mjm), force, 20, 12, ep.control_dt))
    w = worlds.identity(ep.num, mjm.nbody)._replace(
        push=jnp.asarray(force, jnp.float32), push_from=jnp.int32(20), push_until=jnp.int32(32)
    )
    one = lambda t: jax.tree.map(lambda x: jnp.asarray(x)[None], t)  # noqa: E731
    cpu = backend.make("cpu", mjm, ep)
    world, plain = cpu.evaluate(one(g), one(w)), cpu.evaluate(one(g))
    cpu.close()
    # the experiment's push is a perturb world's push on the cpu backend, bitwise; and it moves the episode
    assert np.float32(shoved.fitness).tobytes() == np.asarray(world.fitness[0]).tobytes()
    assert abs(float(shoved.fitness) - float(plain.fitness[0])) > 1.0
    args = ["--forces", "3", "40", "--starts", "2", "--seconds", "1.2", "--out", str(tmp_path)]
    out = push.main(["--best", str(best), *args])
    gait = strict((tmp_path / "push.json").read_text())["gaits"][0]
    assert gait == json.loads(json.dumps(out["gaits"][0]))
    rows, nominal = gait["pushes"], gait["unpushed"]["fitness"]
    assert len(rows) == 8 and {(r["force_N"], r["side"]) for r in rows} == {(f, s) for f in (3, 40) for s in (1, -1)}
    starts = sorted({r["start_s"] for r in rows})  # two, inside the episode, the push ending in time
    assert len(starts) == 2 and 0 < starts[0] < starts[1] <= 1.2 - 0.2 + 1e-9
    assert all(r["share"] == pytest.approx(r["fitness"] / nominal) for r in rows)
    # where the root block is as a push starts: the unpushed state, so one value per start time
    assert len({(r["start_s"], r["root_above_com_m"]) for r in rows}) == 2
    assert all(abs(r["root_above_com_m"]) < 0.3 for r in rows)
    assert gait["per_force"]["40.0"]["pushes"] == 4 and gait["per_force"]["3.0"]["fell"] <= 4
    assert [s["force_N"] for s in gait["standing"]] == [0.0, 3.0, 40.0]
    # at rest the wheel stands 3 N and falls at 40 N: the largest push it takes lies between, to 37/64 N
    assert [s["fell"] for s in gait["standing"]] == [False, False, True]
    takes, falls = gait["standing_takes_N"], gait["standing_falls_N"]
    assert 3.0 <= takes < falls <= 40.0 and falls - takes == pytest.approx(37 / 64)
    assert (tmp_path / "push.png").stat().st_size > 10_000
    (tmp_path / "again").mkdir()
    (tmp_path / "again" / "p.json").write_text((tmp_path / "push.json").read_text())
    push.main(["--replot", str(tmp_path / "again" / "p.json"), "--labels", "wheel"])
    assert (tmp_path / "again" / "p.png").stat().st_size > 10_000
    from mtran_jax.errors import MtranError

    (tmp_path / "bad.json").write_text('{"gaits": []}')
    with pytest.raises(MtranError, match="not a push.json"):
        push.main(["--replot", str(tmp_path / "bad.json")])
    with pytest.raises(SystemExit):
        push.main(["--best", str(best), "--forces", "-1", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        push.main(["--best", str(best), "--labels", "a", "b", "--out", str(tmp_path)])


def test_the_push_a_body_takes_at_rest_is_bracketed_by_the_forces_tried_then_halved():
    from experiments import push

    tried = lambda *fell: [{"force_N": f, "fell": x} for f, x in zip((0.0, 5.0, 10.0), fell, strict=True)]  # noqa: E731
    stands = lambda f: f <= 7.3  # noqa: E731
    lo, hi = push.bracket(stands, tried(False, False, True))
    assert 5.0 <= lo <= 7.3 < hi <= 10.0 and hi - lo == 5.0 / 64
    assert push.bracket(stands, tried(False, False, False)) == (10.0, None)  # nothing tried topples it
    assert push.bracket(lambda f: False, tried(True, True, True)) == (None, 0.0)  # it falls unpushed


def test_rolling_or_turning_is_no_fall_but_ending_on_a_side_is():
    import numpy as np

    from mtran_jax.analysis.playback import fell_over

    def pose(axis, deg):  # free joint: position, then the quaternion of a turn about axis
        h = np.radians(deg) / 2
        return np.r_[0, 0, 0.1, np.cos(h), np.sin(h) * np.asarray(axis, float)]

    com = np.array([[0.0, 0, 0.1], [1.0, 0, 0.1]])  # travels along x: y is across
    start = pose([0, 0, 1], 0)
    assert not fell_over(np.stack([start, pose([0, 1, 0], 250)]), com)  # rolled like a wheel
    assert not fell_over(np.stack([start, pose([0, 0, 1], 90)]), com)  # turned left
    assert fell_over(np.stack([start, pose([1, 0, 0], 90)]), com)  # on its side
    along_y = np.array([0.0, 1.0])  # the travel of another episode (the same start, unpushed) decides
    assert not fell_over(np.stack([start, pose([1, 0, 0], 90)]), com, along_y)
    assert fell_over(np.stack([start, pose([0, 1, 0], 90)]), com, along_y)


def test_the_mujoco_c_scripts_keep_jax_off_the_gpu(monkeypatch):
    # on a GPU host JAX's GPU client takes 75% of the card at start-up; these scripts never need it
    import importlib

    import pytest

    from mtran_jax.run import runner

    class Called(Exception):
        pass

    def cpu_only():
        raise Called

    monkeypatch.setattr(runner, "cpu_only", cpu_only)
    for name in ["basic_cpg", "connection_force", "gait_analysis", "physics_study", "snapshots", "terrains"]:
        with pytest.raises(Called):
            importlib.import_module(f"experiments.{name}").main([])


def test_backend_replay_an_evolved_walker_moves_the_same_on_both_backends(tmp_path):
    # the committed paper-scale thread gait: contact-rich, so agreement is no trivial one
    import pytest

    from experiments import backend_replay
    from mtran_jax.errors import MtranError

    best = GAITS / "thread_calibrated_best.json"
    doc = backend_replay.main(["--best", str(best), "--seconds", "1.5", "--out", str(tmp_path)])
    (row,) = doc["rows"]
    assert row["cpu"]["valid"] and row["mjx"]["valid"]
    assert row["cpu"]["speed_cm_s"] > 5.0  # it walks
    assert abs(row["fitness_change"]) < 0.05 and abs(row["speed_change"]) < 0.05
    assert "thread" in (tmp_path / "backend_replay.md").read_text()
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(MtranError, match="bad.json: not JSON"):
        backend_replay.main(["--best", str(tmp_path / "bad.json"), "--out", str(tmp_path)])


def test_physics_study_compares_levers_on_committed_gaits(tmp_path):
    from experiments import physics_study

    genomes = EXPERIMENTS.parent / "mtran_jax" / "gaits" / "thread.json"
    args = ["--genomes", str(genomes), "--top", "2", "--seconds", "0.9", "--study", "levers", "--out", str(tmp_path)]
    physics_study.main(args)
    rows = strict((tmp_path / "physics_study.json").read_text())["studies"]["levers"]
    assert [r["setting"] for r in rows] == [label for label, _ in physics_study.VARIANTS["levers"]]
    assert rows[0]["keeps"] and rows[0]["median_rel_fitness_change"] == 0.0 and rows[0]["valid"] == 2
    assert not rows[1]["keeps"]  # one solver iteration breaks these gaits (0 of 8 valid at 15 s)
    assert "| box blocks |" in (tmp_path / "physics_study.md").read_text()


def test_f_layouts_evolves_each_guess_at_a_tiny_size(tmp_path):
    from experiments import f_layouts
    from mtran_jax.robot import morphology

    assert sorted(f_layouts.layouts()) == ["spider_fore_aft", "spider_sideways"]
    for name, data in f_layouts.layouts().items():  # each guess is a four-legged body of five modules
        assert len(morphology.parse(data, name).modules) == 5
    # the shipped four_legged_b (fore and aft) evolves in other tests: here the guess of this script alone
    args = ["--out", str(tmp_path), "--seeds", "0", "--population", "4", "--generations", "1", "--seconds", "0.3"]
    f_layouts.main([*args, "--backend", "cpu", "--layouts", "spider_sideways"])
    d = strict((tmp_path / "f_layouts.json").read_text())
    assert [r["layout"] for r in d["rows"]] == ["spider_sideways"]
    assert d["rows"][0]["modules"] == 5 and d["paper"]["speed_cm_s"] == 6.7
    assert "| spider_sideways | 5 |" in (tmp_path / "f_layouts.md").read_text()


def test_transfer_judges_evolved_and_shipped_gaits_in_fresh_worlds(tmp_path):
    from experiments import transfer

    args = ["--out", str(tmp_path), "--configs", "two_module", "--replicas", "1", "2", "--population", "4"]
    args += ["--generations", "1", "--seconds", "0.3", "--worlds", "3", "--eval-backends", "cpu", "--backend", "cpu"]
    from mtran_jax import errors

    args += ["--set", "sensory.attitude_gain=2"]
    shipped = json.loads((GAITS / "thread.json").read_text())
    shipped["settings"]["fitness"]["replicas"] = 3  # a gait evolved over 3 worlds is labelled K = 3, as evolved
    (tmp_path / "k3.json").write_text(json.dumps(shipped))
    doc = transfer.main([*args, "--best", str(tmp_path / "k3.json"), "--sensory", "none", "attitude"])
    rows = doc["rows"]
    assert rows[0]["replicas"] == 3
    cells = [(r["gait"].split()[0], r["replicas"], r["sensory"]) for r in rows[1:]]
    assert cells == [("two_module", k, s) for s in ("none", "attitude") for k in (1, 2)]
    assert len(rows[3]["genome"]["sensor"][0]) == 3 and "sensor" not in rows[1]["genome"]
    from mtran_jax.cli import fidelity

    _, doc3, g3 = fidelity.load_best(tmp_path / "gaits" / "two_module_K1_attitude_seed0.json")  # replayable
    assert doc3["settings"]["sensory"]["inputs"] == "attitude" and g3.sensor.shape == (4, 3)
    assert doc3["settings"]["sensory"]["attitude_gain"] == 2.0 and doc["set"] == ["sensory.attitude_gain=2"]
    assert all(r["chaos"]["draws"] == 4 for r in rows) and "| attitude |" in (tmp_path / "transfer.md").read_text()
    for r in rows:
        j = r["judged"]["cpu"]
        assert j["worlds_valid"] == 3 and j["worlds_fitness_min"] <= j["worlds_fitness_median"]
    assert rows[2]["seconds_per_generation"] > 0 and (tmp_path / "transfer.md").exists()
    assert (tmp_path / "transfer.png").stat().st_size > 10_000
    # a study JSON's follow-up entry is a cell of its own, named by its flags; --replot redraws its plot
    flags = "python experiments/transfer.py --stat q25 --set sensory.attitude_gain=1"
    study = doc | {"follow_up": {"command": flags, "rows": rows[1:3]}}
    study["labelled"] = {"command": flags, "label": "a preset", "rows": rows[1:2]}  # its label, not its flags
    labels = ["K=1\nnone", "K=2\nnone", "K=1\nattitude", "K=2\nattitude", "K=1\nnone\nq25\ngain=1"]
    more = ["K=2\nnone\nq25\ngain=1", "K=1\nnone\na preset"]
    assert list(transfer.cells(study["rows"], study)["two_module"]) == [*labels, *more]
    (tmp_path / "study.json").write_text(json.dumps(study))
    transfer.main(["--replot", str(tmp_path / "study.json")])
    assert (tmp_path / "study.png").stat().st_size > 10_000
    (tmp_path / "bad.json").write_text('{"rows": 3}')
    with pytest.raises(errors.MtranError, match="not a study's JSON"):
        transfer.main(["--replot", str(tmp_path / "bad.json")])
    with pytest.raises(errors.MtranError, match="other values of seeds"):  # its runs are of seed 0, not 0-1
        transfer.main([*args, "--seeds", "0-1", "--sensory", "none"])
    assert rows[0]["judged"]["cpu"]["keeps_own"] is None  # where the shipped gait evolved was not given
    assert rows[1]["evolved_on"] == "cpu" and rows[1]["judged"]["cpu"]["keeps_own"] == rows[1]["judged"]["cpu"]["keeps"]
    judged = {
        "cpu": {"fitness": 200.0, "worlds_fitness_median": 150.0},
        "mjx": {"fitness": 50.0, "worlds_fitness_median": 40.0},
    }
    assert {b: j["keeps_own"] for b, j in transfer.with_own(judged, "cpu").items()} == {"cpu": 0.75, "mjx": 0.2}
    from mtran_jax import settings
    from mtran_jax.model import episode
    from mtran_jax.robot import mjcf, morphology

    cfg = settings.override(settings.defaults(), {"episode.seconds": 0.3})
    morph = morphology.load("two_module")
    mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
    ep = episode.make_episode(mjm, morph, cfg)
    a, b = (transfer.fresh_worlds(cfg, mjm, ep, 3) for _ in range(2))  # every call judges in the same worlds
    assert all((x == y).all() for x, y in zip(a, b, strict=True))
