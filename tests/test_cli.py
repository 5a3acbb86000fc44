import json
import os
import subprocess
import sys

import mujoco
import pytest

from mtran_jax import cli
from mtran_jax.cli import evolve as cli_evolve
from mtran_jax.cli import simulate as cli_simulate
from mtran_jax.errors import MtranError

pytestmark = pytest.mark.slow  # end to end: pytest -m "not slow" leaves these out


def mtran(*args):
    p = subprocess.run([sys.executable, "-m", "mtran_jax.cli", *args], capture_output=True, text=True, timeout=600)
    return p.returncode, p.stdout, p.stderr


THREAD_BEST = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "mtran_jax", "gaits",
                           "thread_calibrated_best.json")  # fmt: skip
BAD = [
    (["validate", "no_such_thing"], "no such file and no preset"),
    (["evolve", "two_module", "--popultion", "5"], "did you mean --population"),
    (
        ["bench", "--no-mjx", "--pops", "10000000000"],
        "population 10000000000 (four_legged): 10,000,000,000 individuals",
    ),
    (["evolve", "two_module", "--population", "8", "--set", "ga.population=10"], "--population 8 and --set ga.popu"),
    (
        ["simulate", "two_module", "--terrain", "uneven", "--set", "physics.terrain=slippery", "--out", "/tmp/s"],
        "--terrain uneven and --set physics.terrain=slippery set the same setting: give one of them",
    ),  # fmt: skip
    (["evolve", "two_module", "--seeds", "0-1", "--set", "run.seed=3"], "give --set run.seed or --seeds, not both"),
    (["evolve", "two_module", "--set", "ga.s_rate=0.2", "--set", "ga.s_rate=0.3"], "ga.s_rate given twice"),
    (
        ["evolve", "two_module", "--coordinator", "nohost", "--num-processes", "1", "--process-id", "0"],
        "coordinator 'nohost': expected HOST:PORT (a port 1 to 65535)",
    ),  # fmt: skip
    (["evolve", "two_module", "--pop", "5"], "--pop 5 (did you mean --population? options are not abbreviated)"),
    (["evolve", "two_module", "--width", "5"], "--width is an option of mtran show, not of mtran evolve"),
    (["evolve", "two_module", "--set", "ga.sratee=0.3"], "unknown setting 'ga.sratee' (did you mean ga.s_rate"),
    (["evolve", "two_module", "--set", "ga.s_rate=-0.5"], "ga.s_rate: must be in (0, 1)"),
    (["evolve", "two_module", "--population", "2"], "ga.population: must be at least 4"),
    (["evolve", "two_module", "--out", "/proc/forbidden"], "not writable"),
    (["evolve", "--resume", "/nonexistent/run"], "not a run folder"),
    (["simulate", "two_module", "--genome", "/no.json", "--out", "/nonexistent/s"], "--genome /no.json: cannot"),
    (
        ["simulate", "four_legged", "--genome", THREAD_BEST, "--out", "/nonexistent/s"],
        f"--genome {THREAD_BEST}: shapes",
    ),
    (["evolve", "two_module", "--seeds", "a-b"], "--seeds"),
    (["evolve", "two_module", "--time-limit", "-5"], "--time-limit"),
    (["evolve", "two_module", "--time-limit", "inf"], "--time-limit"),
    (["evolve", "two_module", "--seeds", ""], "--seeds ''"),
    (["evolve", "two_module", "--seed", "5", "--seeds", "0-1"], "give --seed or --seeds, not both"),
    (["simulate", "two_module", "--seed", "1", "--genome", THREAD_BEST, "--out", "/tmp/s"], "--seed draws a random"),
    (
        ["evolve", "two_module", "--settings", "calibratd"],
        "no settings preset of that name (calibrated, fig5_fit, robust)",
    ),
    (["evolve", "two_module", "--backend", "warp", "--deterministic"], "not bitwise repeatable"),
    (["evolve", "two_module", "--set", "run.backend=warp", "--deterministic"], "not bitwise repeatable"),
    (["evolve", "two_module", "--backend", "vortex"], "invalid choice: 'vortex'"),
    (["bench", "--no-mjx", "--set", "physics.rot=centre"], "unknown setting 'physics.rot'"),
    (["bench", "--devices", "1", "64", "--configs", "two_module"], "--devices 64: this host has 1 local device(s)"),
    (["bench", "--no-mjx", "--set", "physics.root=top"], "physics.root"),
    (["bench", "--no-mjx", "--pops", "0"], "argument --pops: must be at least 1, got 0"),
    (["bench", "--no-mjx", "--repeats", "two"], "argument --repeats: expected an integer, got 'two'"),
    (["bench", "--no-mjx", "--out", "/proc/b.json"], "/proc/b.json: No such file or directory"),  # before timing
    (["bench", "--no-mjx", "--backends", "warp"], "--no-mjx times the cpu backend alone"),
    (["bench", "--no-mjx", "--cpu-pops"], "nothing to do"),
    (["compare", "/nonexistent", "--out", "/proc/c"], "/nonexistent: not a run folder"),
    (["evolve", "two_module", "--num-processes", "2", "--process-id", "0"], "give --coordinator too"),
    (
        ["evolve", "two_module", "--generations", "3", "--quiet", "--generations", "1"],
        "argument --generations: given twice (--generations 3 and --generations 1)",
    ),  # the later would win
    (["simulate", "two_module", "--out", "/tmp/s", "--no-video", "--no-video"], "argument --no-video: given twice"),
    (["evolve", "two_module", "--out", ""], "argument --out: an empty name"),  # it fell back to runs/two_module
    (["evolve", "two_module", "--set", "cpg.k=1e308"], "setting cpg.k: 1e+308 is out of range (|value| <= 1e+12)"),
    (["evolve", "two_module", "--optimizer", "evosax:CMA-ES"], "expected evosax:NAME"),
    (["evolve", "two_module", "--optimizer", "cma"], "argument --optimizer: 'cma' is not one of ga, es"),
    (
        ["evolve", "two_module", "--coordinator", "localhost:1", "--num-processes", "2", "--process-id", "5"],
        "process id 5 is not in 0..1",
    ),
]


@pytest.mark.hostile
@pytest.mark.parametrize("args,message", BAD, ids=[" ".join(b[0][:3]) for b in BAD])
def test_bad_input_is_one_line_and_nonzero(args, message):
    rc, out, err = mtran(*args)
    assert rc == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0], err
    assert "Traceback" not in err


SCRIPT_BAD = [  # the benchmark and experiment scripts (run from the checkout) end bad input the same way
    (["benchmarks/plot_throughput.py", "/nonexistent.json", "--out", "t.png"], "/nonexistent.json: cannot read"),
    (["benchmarks/cost_model.py", "--merge", "README.md", "--out", "cm"], "README.md: no cost-model rows"),
    (["benchmarks/same_metrics.py", "/nonexistent"], "give two run folders or more"),
    (["experiments/fig8_tables.py", "--confgs", "wheel"], "did you mean --configs"),  # an option with choices
    (["experiments/gait_analysis.py", "--best", "mtran_jax/gaits/four_legged.json"], "not a best.json"),
    (["benchmarks/seeds_batch.py", "--seeds", "0"], "argument --seeds: must be at least 1, got 0"),
    (["experiments/basic_cpg.py", "--out", "README.md"], "README.md: a file, not a folder"),  # any file error
    (
        ["experiments/basic_cpg.py", "--seed", "99999999999"],
        "--seed: seed 99999999999 is not an integer with |value| <",
    ),
    (["benchmarks/determinism.py", "--population", "0"], "argument --population: must be at least 1, got 0"),
    (["experiments/gait_analysis.py", "--push", "nan"], "argument --push: expected a finite number, got 'nan'"),
    (
        ["experiments/gait_analysis.py", "--best", "mtran_jax/gaits/thread_calibrated_best.json"],
        "these figures are of configuration (a), four_legged",  # its CPGs 6 and 8, its legs: an IndexError
    ),
    (["experiments/fig8_tables.py", "--configs", "wheel", "wheel"], "argument --configs: wheel given twice"),
    (["experiments/transfer.py", "--set", "a=1"], "unknown setting 'a' (did you mean cpg.a, fitness.a?)"),
    (["experiments/transfer.py", "--generations", "0"], "--generations 0 judges the --best gaits only"),  # empty table
    (
        ["experiments/fig8_tables.py", "--set", "ga.s_rate=0.2", "--set", "ga.s_rate = 0.3"],
        "argument --set: ga.s_rate given twice (ga.s_rate=0.2 and ga.s_rate=0.3)",  # the later would win
    ),
]


@pytest.mark.parametrize("args,message", SCRIPT_BAD, ids=[b[0][0].split("/")[1] for b in SCRIPT_BAD])
def test_a_script_ends_bad_input_with_one_line(args, message, tmp_path):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    args = [str(tmp_path / a) if a in ("t.png", "cm") else a for a in args]
    p = subprocess.run([sys.executable, *args], cwd=root, capture_output=True, text=True, timeout=300)
    lines = [line for line in p.stderr.splitlines() if line.strip() and "warp" not in line]
    assert p.returncode == 2 and len(lines) == 1 and message in lines[0], p.stderr
    assert lines[0].startswith(os.path.basename(args[0]) + ": error: ")


def test_bench_passes_its_options_to_the_benchmark(tmp_path):
    out = tmp_path / "b.json"
    rc, _, err = mtran("bench", "--no-mjx", "--configs", "two_module", "--pops", "4", "--seconds", "0.15",
                       "--repeats", "1", "--out", str(out))  # fmt: skip
    assert rc == 0, err
    (row,) = json.loads(out.read_text())["rows"]
    assert row["config"] == "two_module" and row["cpu"]["steps_per_s"] > 0 and "mjx" not in row


def test_bad_configuration_file(tmp_path):
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"modules": [{"active": [0, 0, 0], "passive": [1, 0, 0], "axis": "x"}]}))
    rc, out, err = mtran("validate", str(p))
    assert rc == 2 and "axis parallel to the module" in err and len(err.strip().splitlines()) == 1


@pytest.mark.hostile
def test_an_episode_too_long_to_record_is_one_line(tmp_path):
    rc, _, err = mtran("simulate", "two_module", "--seconds", "1e9", "--no-video", "--out", str(tmp_path / "s"))
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert "setting episode.seconds: recording one episode of 1e+09 s needs about" in err
    assert not any((tmp_path / "s").iterdir())


@pytest.mark.hostile
def test_a_best_json_with_broken_settings_is_named(tmp_path):
    best = json.loads(open(THREAD_BEST).read())
    best["settings"]["ga"]["population"] = -5
    (tmp_path / "b.json").write_text(json.dumps(best))
    rc, _, err = mtran("simulate", "thread", "--genome", str(tmp_path / "b.json"), "--out", str(tmp_path / "s"))
    said = f"mtran simulate: error: --genome {tmp_path / 'b.json'}: its settings: "
    assert rc == 2 and err.strip() == said + "setting ga.population: must be at least 4"


def test_validate_show_export(tmp_path, capsys):
    assert cli.main(["validate", "wheel"]) == 0
    png = tmp_path / "w.png"
    assert cli.main(["show", "wheel", "--out", str(png), "--width", "160", "--height", "120"]) == 0
    assert png.stat().st_size > 1000
    # the wheel's 12 joints all turn about its axle: a planar mechanism; (a)'s legs also swing about x
    assert "joint axes at rest: 12 along y (planar: no joint moves the body across y)" in capsys.readouterr().out
    assert cli.main(["show", "four_legged"]) == 0
    assert "joint axes at rest: 2 along x, 16 along y\n" in capsys.readouterr().out
    xml = tmp_path / "m.xml"
    assert cli.main(["export-mjcf", "four_legged", "--out", str(xml)]) == 0
    assert cli.main(["export-mjcf", "two_module", "--out", str(tmp_path / "new" / "m.xml")]) == 0  # folders made
    assert cli.main(["export-mjcf", "two_module", "--out", str(xml / "m.xml")]) == 2  # a file on the way
    assert mujoco.MjModel.from_xml_path(str(xml)).nu == 18


def test_simulate_writes_metrics_trajectory_plot_video(tmp_path):
    out = tmp_path / "sim"
    assert cli.main(["simulate", "two_module", "--seconds", "0.6", "--seed", "3", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert {"fitness", "length", "width", "loss", "frequency", "speed_cm_s", "valid"} <= set(m)
    assert (out / "trajectory.csv").read_text().startswith("time_s,m0_j0_angle")
    assert (out / "trajectory.png").exists()
    assert (out / "video.gif").exists() or (out / "video.mp4").exists()


def test_videos_are_mp4_at_640x480_out_of_the_box_and_a_gif_said_in_one_line_without_ffmpeg(tmp_path, monkeypatch):
    import subprocess as sp

    import imageio_ffmpeg

    from mtran_jax.analysis import render
    from mtran_jax.robot import mjcf, morphology

    m = mjcf.build_model(morphology.load("two_module"))
    q = mjcf.init_data(m).qpos
    said = []
    path = render.video(m, [q, q, q], tmp_path / "v.mp4", fps=10, say=said.append)  # headless EGL: .ci/run
    assert render.encoder() == imageio_ffmpeg.get_ffmpeg_exe()  # a base dependency's ffmpeg
    assert path.suffix == ".mp4" and path.stat().st_size > 0 and said == []
    probe = sp.run([render.encoder(), "-i", str(path)], capture_output=True, text=True)
    assert "640x480" in probe.stderr and "h264" in probe.stderr
    monkeypatch.setattr(render, "encoder", lambda: None)
    path = render.video(m, [q, q, q], tmp_path / "w.mp4", fps=10, say=said.append)
    assert path == tmp_path / "w.gif" and path.stat().st_size > 0
    assert said == ["video: no MP4 (no ffmpeg: neither imageio-ffmpeg's nor one on PATH): a GIF instead"]


def test_evolve_then_resume_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "run"
    args = [
        "evolve",
        "two_module",
        "--population",
        "6",
        "--generations",
        "2",
        "--seconds",
        "0.45",
        "--backend",
        "cpu",
        "--out",
        str(out),
        "--quiet",
        "--set",
        "ga.stop_tolerance=0",
    ]
    assert cli.main(args) == 0
    assert [f.name for f in out.glob("best_gait.*")] in (["best_gait.mp4"], ["best_gait.gif"])
    rc, _, err = mtran("evolve", "two_module", "--out", str(out), "--backend", "cpu")
    assert rc == 2 and "--resume" in err
    assert cli.main(["evolve", "--resume", str(out), "--generations", "3", "--quiet", "--no-video"]) == 0
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 3
    # a resumable setting on top of the run's own settings is taken; another one is refused
    resumed = ["--generations", "4", "--set", "run.devices=1", "--quiet", "--no-video"]
    assert cli.main(["evolve", "--resume", str(out), *resumed]) == 0
    rc, _, err = mtran("evolve", "--resume", str(out), "--set", "ga.s_rate=0.5")
    assert rc == 2 and "ga.s_rate" in err and len(err.strip().splitlines()) == 1
    # what a resume cannot change is refused, never ignored: the structure, the seeds, a terrain, the folder
    refused = [
        (["wheel"], "another configuration than wheel"),
        (["--seeds", "0-1"], "seeds"),
        (["--terrain", "sticky"], "physics.terrain"),
        (["--out", str(tmp_path / "x")], "stays in its folder"),
        (["--force"], "stays in its folder"),
    ]
    for extra, said in refused:
        assert cli.main(["evolve", "--resume", str(out), "--generations", "5", *extra]) == 2, extra
        assert said in capsys.readouterr().err
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 4
    # its best gait replays under the run's own settings (0.45 s episodes): the recorded fitness, bitwise
    best = json.loads((out / "best.json").read_text())
    assert cli.main(["simulate", "two_module", "--genome", str(out / "best.json"), "--out", str(tmp_path / "s"),
                     "--no-video"]) == 0  # fmt: skip
    assert json.loads((tmp_path / "s" / "metrics.json").read_text())["fitness"] == best["fitness"]
    # best.json keeps its structure: without a configuration it replays on its own, bitwise the same
    assert best["configuration"]["modules"] == json.loads((out / "config.json").read_text())["configuration"]["modules"]
    assert cli.main(["simulate", "--genome", str(out / "best.json"), "--out", str(tmp_path / "s2"), "--no-video"]) == 0
    assert json.loads((tmp_path / "s2" / "metrics.json").read_text())["fitness"] == best["fitness"]


def test_the_calibrated_settings_preset_changes_only_the_motor(tmp_path):
    from mtran_jax import settings

    base, cal = settings.defaults(), settings.from_file("calibrated")
    changed = {f"{ns}.{k}" for ns in base for k in base[ns] if base[ns][k] != cal[ns][k]}
    assert changed == {"motor.no_load_speed"} and cal["motor"]["no_load_speed"] == pytest.approx(3.14159265)
    xml = tmp_path / "m.xml"
    assert cli.main(["export-mjcf", "two_module", "--settings", "calibrated", "--out", str(xml)]) == 0
    m = mujoco.MjModel.from_xml_path(str(xml))
    assert m.actuator_biasprm[0, 2] == pytest.approx(-1.9 / 3.14159265, rel=1e-5)  # tau = Ts u - (Ts/w0) omega


def test_the_robust_settings_preset_turns_on_replicas_the_sensory_cpg_and_the_push_by_mass_only():
    from mtran_jax import settings

    base, rob = settings.defaults(), settings.from_file("robust")
    changed = {f"{ns}.{k}" for ns in base for k in base[ns] if base[ns][k] != rob[ns][k]}
    assert changed == {
        "fitness.replicas",
        "sensory.inputs",
        "sensory.attitude_gain",
        "perturb.push_force",
        "perturb.push_accel",
    }
    assert rob["perturb"]["push_force"] == 0 and rob["perturb"]["push_accel"] == 2.8
    assert rob["fitness"]["replicas"] == 8 and rob["fitness"]["replica_stat"] == "mean"
    assert rob["sensory"]["inputs"] == "attitude" and rob["sensory"]["attitude_gain"] == 1.0
    assert rob["sensory"]["start"] == "random"


@pytest.mark.parametrize("value,expected", [(None, True), ("0", False)])
def test_gpu_runs_are_deterministic_unless_turned_off(value, expected):
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "MTRAN_DETERMINISTIC")}
    if value is not None:
        env["MTRAN_DETERMINISTIC"] = value
    code = "import os, mtran_jax; print(os.environ.get('XLA_FLAGS', ''))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert ("--xla_gpu_deterministic_ops=true" in out) is expected


def test_the_deterministic_flag_is_set_before_jax_starts_and_recorded(tmp_path):
    """Also: an evolve keeps its compiled programs in the user's cache folder (JAX's persistent cache)."""
    drop = (
        "XLA_FLAGS",
        "MTRAN_DETERMINISTIC",
        "JAX_COMPILATION_CACHE_DIR",
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS",
    )
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env |= {"MTRAN_DETERMINISTIC": "0", "XDG_CACHE_HOME": str(tmp_path / "cache")}
    out = tmp_path / "r"
    run = f"evolve two_module --deterministic --population 4 --generations 1 --seconds 0.15 --out {out} --quiet"
    run += " --no-video --set robustness.worlds=0 --set robustness.chaos=0"  # the flag and the cache, not the report
    code = f"import os; from mtran_jax import cli; cli.main({run.split()!r}); print(os.environ['XLA_FLAGS'])"
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0 and "xla_gpu_deterministic_ops=true" in p.stdout, p.stderr[-500:]
    doc = json.loads((out / "config.json").read_text())
    assert doc["deterministic"] is True and doc["backend"] == "cpu"
    assert any((tmp_path / "cache" / "mtran_jax" / "jax").iterdir())  # the GA step compiles for over 1 s


def test_a_cpu_run_keeps_jax_off_the_gpu(tmp_path):
    # JAX's GPU client takes 75% of the card at start-up: a cpu-backend run must not start it
    (tmp_path / "config.json").write_text(json.dumps({"backend": "cpu"}))
    args = cli.parser().parse_args(["evolve", "--resume", str(tmp_path)])
    assert cli_evolve._intended_backend(args) == "cpu"
    (tmp_path / "config.json").write_text(json.dumps({"backend": "mjx"}))
    assert cli_evolve._intended_backend(args) == "mjx"
    assert (
        cli_evolve._intended_backend(cli.parser().parse_args(["evolve", "two_module", "--set", "run.backend=cpu"]))
        == "cpu"
    )
    assert cli_evolve._intended_backend(cli.parser().parse_args(["evolve", "two_module"])) == "auto"
    run = (
        f"evolve two_module --backend cpu --population 4 --generations 1 --seconds 0.15 --out {tmp_path / 'r'} --quiet"
        " --no-video --set robustness.worlds=0 --set robustness.chaos=0"
    )
    code = f"import jax; from mtran_jax import cli; cli.main({run.split()!r}); print(jax.config.jax_platforms)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0 and out.stdout.strip().splitlines()[-1] == "cpu", out.stderr[-500:]
    code = (
        "import jax; from mtran_jax import cli; cli.main(['validate', 'two_module']); print(jax.config.jax_platforms)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.stdout.strip().splitlines()[-1] == "cpu"  # the MuJoCo C commands too


def test_the_documented_minimum_population_runs_without_islands():
    from mtran_jax import settings

    assert settings.override(settings.defaults(), {"ga.population": 4})["ga"]["population"] == 4
    with pytest.raises(Exception, match=r"island.migrants: must be under the survivors \(2\) when island.interval"):
        settings.override(settings.defaults(), {"ga.population": 4, "island.interval": 5})


def test_a_time_limit_shorter_than_the_start_up_is_an_error_not_a_silent_stop(tmp_path):
    rc, out, err = mtran(
        "evolve",
        "two_module",
        "--time-limit",
        "0.001",
        "--population",
        "4",
        "--seconds",
        "0.15",
        "--out",
        str(tmp_path / "r"),
    )
    assert rc == 2 and "reached before the first generation" in err.strip().splitlines()[-1], err[-500:]


def test_compare_puts_a_seeds_batch_in_one_plot_and_table(tmp_path):
    run = tmp_path / "b"
    args = ["evolve", "two_module", "--backend", "cpu", "--seeds", "0-2", "--population", "4", "--generations", "2"]
    assert cli.main([*args, "--seconds", "0.15", "--out", str(run), "--quiet"]) == 0
    assert cli.main(["compare", str(run), "--out", str(tmp_path / "c")]) == 0
    doc = json.loads((tmp_path / "c" / "compare.json").read_text())
    assert len(doc["runs"]) == 3 and len(doc["median_best_per_generation"]) == 2
    assert (tmp_path / "c" / "compare.png").stat().st_size > 0 and "| run |" in (
        tmp_path / "c" / "compare.md"
    ).read_text()
    assert [(r["structure"], r["backend"]) for r in doc["runs"]] == [("two_module", "cpu")] * 3
    other = ["evolve", "single", "--backend", "cpu", "--population", "4", "--generations", "1", "--seconds", "0.15"]
    assert cli.main([*other, "--out", str(tmp_path / "one"), "--quiet", "--no-video"]) == 0
    assert cli.main(["compare", str(run), str(tmp_path / "one"), "--out", str(tmp_path / "mixed")]) == 0
    mixed = json.loads((tmp_path / "mixed" / "compare.json").read_text())
    assert {k: v["runs"] for k, v in mixed["best_fitness_by_structure"].items()} == {"single": 1, "two_module": 3}
    text = (tmp_path / "mixed" / "compare.md").read_text()  # each structure's runs apart: eq. 7's scale is its own
    assert "| single | cpu |" in text and "over 3 runs of two_module" in text and "runs of 2 structures" in text
    (tmp_path / "one" / "config.json").write_text("[1, 2]")  # JSON, but not a run's: its columns stay empty
    assert cli.main(["compare", str(tmp_path / "one"), str(run), "--out", str(tmp_path / "odd")]) == 0
    assert "| - | - |" in (tmp_path / "odd" / "compare.md").read_text()
    rc, _, err = mtran("compare", str(tmp_path / "nothing"), "--out", str(tmp_path / "d"))
    assert rc == 2 and "not a run folder" in err and len(err.strip().splitlines()) == 1


def test_a_run_that_keeps_no_individual_valid_warns_and_exits_1_with_its_folder_kept(tmp_path):
    out = tmp_path / "r"
    rc, stdout, err = mtran("evolve", "two_module", "--backend", "cpu", "--population", "4", "--generations", "2",
                            "--seconds", "0.3", "--set", "motor.stall_torque=1e9", "--no-video", "--quiet",
                            "--out", str(out))  # fmt: skip
    assert rc == 1 and "Traceback" not in err
    assert err.count("warning: seed 0, generation 1: no individual stayed valid") == 1  # once, not per generation
    assert err.strip().splitlines()[-1] == (
        "mtran evolve: error: no valid gait found for seed 0 (every individual failed: non-finite physics or past "
        f"the limits; see the warnings); the run is kept in {out}"
    )
    assert (out / "config.json").exists() and (out / "best.json").exists() and '"best_fitness": -1000000.0' in stdout


def test_resuming_past_a_damaged_checkpoint_is_quiet(tmp_path):
    """One bit flipped in the newest checkpoint's data: one warning line, no third-party traceback."""
    run = ["--population", "6", "--seconds", "0.3", "--backend", "cpu", "--quiet", "--no-video"]
    run += ["--set", "robustness.worlds=0", "--set", "robustness.chaos=0"]  # the checkpoints, not the report
    rc, _, _ = mtran("evolve", "two_module", "--out", str(tmp_path / "r"), "--generations", "3", *run)
    assert rc == 0 and (tmp_path / "r" / "fitness.png").exists() and not list((tmp_path / "r").glob("best_gait.*"))
    for f in (tmp_path / "r" / "checkpoints" / "3" / "state" / "d").iterdir():
        b = bytearray(f.read_bytes())
        b[len(b) // 2] ^= 0xFF
        f.write_bytes(bytes(b))
    rc, out, err = mtran("evolve", "--resume", str(tmp_path / "r"), "--generations", "4", "--quiet", "--no-video")
    assert rc == 0 and "Traceback" not in err, err
    assert "checkpoint 3" in err and "damaged" in err and "resumed" in err and "at generation 2" in err
    assert json.loads(out.splitlines()[-1])["seed"] == 0 and (tmp_path / "r" / "damaged_checkpoints" / "3").is_dir()
    for f in (tmp_path / "r" / "checkpoints").rglob("d/*"):  # none readable: orbax's late callbacks stay quiet
        f.write_bytes(b"garbage")
    for _ in range(3):  # they came in most tries, not every one
        rc, _, err = mtran("evolve", "--resume", str(tmp_path / "r"), "--generations", "5", "--quiet")
        assert rc == 2 and err.splitlines()[-1].endswith("damaged") and "Traceback" not in err, err


def test_a_script_stops_where_a_signal_stopped_its_run(tmp_path, capsys):
    from mtran_jax import cli
    from mtran_jax.run import runner

    stopped = runner.Result(tmp_path, [[{}]], [], ["signal at generation 3"], interrupted_at=3)
    with pytest.raises(SystemExit) as e:  # not a traceback from its empty best, nor a partial table
        cli.script(lambda: runner.finished(stopped))
    said = f"interrupted: stopped by a signal at generation 3, checkpointed in {tmp_path}: the same command goes on"
    assert e.value.code == 130 and said in capsys.readouterr().err
    done = runner.Result(None, [], [], [])
    assert runner.finished(done) is done


def test_simulate_takes_a_run_folder_and_names_a_batch_s_best_seed(tmp_path, capsys):
    from mtran_jax import cli

    for seed, fit in ((0, 1.5), (1, 7.25)):
        (tmp_path / f"seed_{seed}").mkdir()
        (tmp_path / f"seed_{seed}" / "best.json").write_text(json.dumps({"fitness": fit}))
    for given in (tmp_path, tmp_path / "best.json"):  # a batch keeps no best.json of its own
        assert cli.main(["simulate", "--genome", str(given), "--out", str(tmp_path / "s")]) == 2
        said = capsys.readouterr().err
        assert (
            f"is a batch of 2 seeds, one best.json each: give one, e.g. the best, {tmp_path}/seed_1/best.json" in said
        )
    assert cli_simulate._read_genome_file(str(tmp_path / "seed_0")) == {"fitness": 1.5}  # a run folder: its best.json
    from mtran_jax.cli import fidelity

    with pytest.raises(MtranError, match="is a batch of 2 seeds"):  # the scripts' --best, the same rule
        fidelity.load_genomes(tmp_path)


def test_simulate_of_a_failed_episode_writes_its_files_and_exits_1(tmp_path):
    out = tmp_path / "s"
    args = ["simulate", "two_module", "--set", "episode.com_height_limit=0.001", "--seconds", "0.3", "--out", str(out)]
    rc, stdout, err = mtran(*args, "--no-video")
    assert rc == 1 and "mtran simulate: error: the episode failed" in err and "Traceback" not in err
    doc = json.loads((out / "metrics.json").read_text(), parse_constant=pytest.fail)  # strict JSON: no NaN
    assert doc["valid"] == 0.0 and doc["speed"] is None and doc["fitness"] == -1e6 and json.loads(stdout) == doc
    assert (out / "trajectory.csv").exists()


def test_a_backend_jax_cannot_start_is_one_line(tmp_path):
    env = {**os.environ, "JAX_PLATFORMS": "no_such_device"}  # as a JAX_PLATFORMS=cuda on a machine without one
    p = subprocess.run([sys.executable, "-m", "mtran_jax.cli", "evolve", "two_module", "--out", str(tmp_path / "r")],
                       capture_output=True, text=True, timeout=300, env=env)  # fmt: skip
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert "mtran evolve: error: JAX could not start JAX_PLATFORMS=no_such_device: " in p.stderr
    assert not (tmp_path / "r").exists()
    env = {**os.environ, "MUJOCO_GL": "bogus"}  # `import mujoco` refuses it
    p = subprocess.run([sys.executable, "-m", "mtran_jax.cli", "validate", "two_module"],
                       capture_output=True, text=True, timeout=300, env=env)  # fmt: skip
    assert p.returncode == 2 and p.stderr.strip() == (
        "mtran validate: error: MUJOCO_GL=bogus: not a renderer MuJoCo knows (egl, osmesa, glfw or disabled)"
    )
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # a script imports mujoco at its top
    p = subprocess.run([sys.executable, "experiments/terrains.py", "--best", THREAD_BEST, "--out", str(tmp_path)],
                       cwd=root, capture_output=True, text=True, timeout=300, env=env)  # fmt: skip
    assert p.returncode == 2 and p.stderr.strip() == (
        "terrains.py: error: MUJOCO_GL=bogus: not a renderer MuJoCo knows (egl, osmesa, glfw or disabled)"
    )


@pytest.mark.hostile
@pytest.mark.parametrize(
    "env, said",
    [
        ({"JAX_PLATFORMS": "bogus"}, "JAX could not start JAX_PLATFORMS=bogus: 'bogus' is not a platform JAX knows"),
        ({"XLA_FLAGS": "--bogus"}, "XLA_FLAGS='--bogus': XLA refuses it (Unknown flag in XLA_FLAGS: --bogus)"),
    ],
)
def test_an_environment_jax_or_xla_refuse_is_one_line_whatever_the_backend(tmp_path, env, said):
    """Before: JAX_PLATFORMS=bogus passed unseen under --backend cpu; XLA_FLAGS=--bogus was XLA's fatal log."""
    for args in (["evolve", "two_module", "--backend", "cpu", "--out", str(tmp_path / "r")], ["validate", "wheel"]):
        p = subprocess.run([sys.executable, "-m", "mtran_jax.cli", *args], capture_output=True, text=True,
                           env={**os.environ, **env}, timeout=300)  # fmt: skip
        lines = p.stderr.strip().splitlines()
        assert p.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"mtran {args[0]}: error: {said}"), lines
    p = subprocess.run([sys.executable, "experiments/basic_cpg.py", "--out", str(tmp_path / "b")], capture_output=True,
                       text=True, env={**os.environ, **env}, timeout=300)  # fmt: skip
    assert p.returncode == 2 and said in p.stderr and "Traceback" not in p.stderr and not (tmp_path / "r").exists()


@pytest.mark.hostile
@pytest.mark.parametrize("value", ["true", '"1"', "null"])
def test_a_genome_entry_that_is_no_json_number_is_refused_naming_it(tmp_path, value):
    g = json.loads(open(THREAD_BEST).read())["genome"]
    text = json.dumps(g).replace('"weights": [[0', f'"weights": [[{value}', 1)
    (tmp_path / "g.json").write_text(text)
    rc, _, err = mtran("simulate", "thread", "--genome", str(tmp_path / "g.json"), "--out", str(tmp_path / "s"))
    assert rc == 2 and f"weights[0][0] = {json.loads(value)!r}: not a JSON number" in err, err
