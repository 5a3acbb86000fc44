import json
import math
import os
from pathlib import Path

import jax
import numpy as np
import pytest

pytestmark = pytest.mark.slow  # end to end: pytest -m "not slow" leaves these out


def test_benchmark_runs_end_to_end_at_a_tiny_size(tmp_path):
    from benchmarks import throughput

    out = tmp_path / "b.json"
    throughput.main(
        [
            "--configs",
            "two_module",
            "--pops",
            "8",
            "--seconds",
            "1.0",
            "--repeats",
            "1",
            "--devices",
            "1",
            "--out",
            str(out),
        ]
    )
    d = json.loads(out.read_text())
    assert {"cpu", "cores", "device", "jax", "mujoco"} <= set(d["host"])
    row = d["rows"][0]
    for side in ("mjx", "cpu"):
        for k in ("run_s", "steps_per_s", "s_per_generation_15s"):
            assert math.isfinite(row[side][k]) and row[side][k] > 0
    assert row["mjx"]["compile_s"] > 0 and math.isfinite(row["mjx_over_cpu"]) and row["mjx"]["devices"] == 1


def test_cost_model_and_plot_run_at_a_tiny_size(tmp_path):
    from benchmarks import cost_model, plot_throughput

    cost_model.main(["--modules", "2", "3", "--pops", "4", "--seconds", "0.15", "--out", str(tmp_path)])
    d = json.loads((tmp_path / "cost_model.json").read_text())
    assert [r["modules"] for r in d["rows"]] == [2, 3] and all(r["steps_per_s"] > 0 for r in d["rows"])
    assert (tmp_path / "cost_model.png").exists()
    # the GPU points of three device calls in one plot: a log's JSON lines (its throughput rows left out) and a JSON
    fixtures = Path(__file__).resolve().parent / "fixtures"
    logs = [fixtures / "cost_model_log.txt", fixtures / "cost_model_h100.json"]
    merged = cost_model.main(["--merge", *map(str, logs), "--out", str(tmp_path / "m")])
    assert [(r["modules"], r["backend"]) for r in merged] == [(2, "cpu"), (2, "mjx"), (18, "cpu"), (18, "mjx")]
    assert (tmp_path / "m" / "cost_model.png").stat().st_size > 1000
    src = fixtures / "throughput_h100.json"
    plot_throughput.main([str(src), "--out", str(tmp_path / "t.png"), "--table", str(tmp_path / "t.md")])
    assert (tmp_path / "t.png").stat().st_size > 1000
    # an H100 file: (a) on MJX at 150, 4,096 and 16,384 (its CPU rows included compilation: not plotted)
    rows = (tmp_path / "t.md").read_text().splitlines()
    assert rows[0].startswith("| config | backend | 150 | ") and rows[0].endswith("| 16,384 |")
    assert len(rows) == 3 and rows[2].startswith("| four_legged | mjx | ") and "838,888" in rows[2]


def test_seeds_batch_benchmark_runs_at_a_tiny_size(tmp_path):
    from benchmarks import seeds_batch

    out = tmp_path / "s.json"
    seeds_batch.main(
        [
            "--config",
            "two_module",
            "--seeds",
            "2",
            "--population",
            "6",
            "--generations",
            "2",
            "--seconds",
            "0.3",
            "--backend",
            "cpu",
            "--out",
            str(out),
        ]
    )
    d = json.loads(out.read_text())
    assert d["batch"]["seeds"] == 2 and len(d["batch"]["seconds"]) == 2
    assert math.isfinite(d["speedup"]) and d["speedup"] > 0


def test_seeds_identity_benchmark_on_the_cpu_backend_finds_them_identical():
    from benchmarks import seeds_identity

    doc = seeds_identity.main(["--backend", "cpu", "--population", "6", "--generations", "2", "--seconds", "0.3"])
    assert [r["identical"] for r in doc["rows"]] == [True, True]


def test_determinism_check_runs_and_finds_the_cpu_repeatable(tmp_path):
    from benchmarks import determinism

    out = tmp_path / "d.json"
    doc = determinism.main(["--config", "two_module", "--population", "8", "--seconds", "1.0", "--out", str(out)])
    saved = json.loads(out.read_text())
    assert len(saved["fitness"]) == 8 and all(math.isfinite(f) for f in saved["fitness"])
    assert doc["identical_in_process"] and doc["max_abs_difference"] == 0.0  # XLA:CPU is deterministic


def test_same_metrics_ignores_wall_time_and_sees_any_other_difference(tmp_path):
    from benchmarks import same_metrics

    for name, best in [("a", 1.0), ("b", 1.0), ("c", 1.5)]:
        (tmp_path / name).mkdir()
        row = {"generation": 1, "best": best, "mean": 0.5, "speed": 0.01, "frequency": 1.0}
        rows = [row | {"seconds": float(ord(name))}]
        (tmp_path / name / "metrics.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    doc = same_metrics.main([str(tmp_path / n) for n in "abc"])
    assert doc == {"generations": [1, 1, 1], "equal to the first": [True, False]}


def test_the_fidelity_rule_judges_a_chaotic_set_on_validity_alone():
    from mtran_jax.cli import bench, fidelity

    ref = {"fitness": [100.0, 200.0, 300.0], "speed": [0.1, 0.2, 0.3], "valid": [True, True, True]}
    moved = {"fitness": [110.0, 220.0, 330.0], "speed": [0.1, 0.2, 0.3], "valid": [True, True, True]}
    calm, wild = fidelity.own_spread(ref, ref), fidelity.own_spread(ref, moved)
    assert calm == {"fitness": 0.0, "speed": 0.0, "chaotic": False}
    assert wild["chaotic"] and abs(wild["fitness"] - 0.1) < 1e-12 and wild["speed"] == 0.0
    assert fidelity.compare(ref, moved)["keeps"] is False and fidelity.compare(ref, moved, calm)["keeps"] is False
    assert (
        fidelity.compare(ref, moved, wild)["keeps"] is None and fidelity.compare(ref, moved, wild)["own_spread"] == wild
    )
    lost = moved | {"valid": [True, False, True]}
    assert fidelity.compare(ref, lost, wild)["keeps"] is False  # chaos excuses the size of a change, not a failure
    assert fidelity.compare(ref, ref, calm)["keeps"] is True
    # an invalid genome (WORST fitness, NaN speed) counts as lost, not as a change of 1e6 or a NaN median
    failed = {"fitness": [110.0, -1e6, 330.0], "speed": [0.1, float("nan"), 0.3], "valid": [True, False, True]}
    c = fidelity.compare(ref, failed)
    assert c["median_fitness"] == 220.0 and abs(c["median_speed_cm_s"] - 20.0) < 1e-9 and c["valid"] == 2
    assert abs(c["median_rel_fitness_change"] - 0.1) < 1e-12 and c["median_rel_speed_change"] == 0.0
    assert c["keeps"] is False
    none = {"fitness": [-1e6] * 3, "speed": [float("nan")] * 3, "valid": [False] * 3}
    c = fidelity.compare(ref, none)
    assert np.isnan(c["median_fitness"]) and np.isnan(c["median_rel_speed_change"]) and c["keeps"] is False
    g = fidelity.jittered(fidelity.genome.Genome(np.zeros((1, 2, 2), np.int8), np.full((1, 2, 4), 2.0, np.float32)))
    assert np.allclose(g.init, 2.0 * (1 + fidelity.JITTER), rtol=1e-7, atol=0) and not np.any(g.init == 2.0)
    assert bench.verdict([{"keeps": True}, {"keeps": None}]) is True
    assert bench.verdict([{"keeps": True}, {"keeps": False}]) is False and bench.verdict([{"keeps": None}]) is None


def test_gait_sets_on_one_backend_build_score_as_on_their_own(two_module):
    from mtran_jax.cli import fidelity
    from mtran_jax.model import genome

    morph, _, _, cfg = two_module
    g = genome.population(jax.random.PRNGKey(3), 3, morph.num, cfg)
    both = fidelity.evaluate_sets(morph, cfg, [g, fidelity.jittered(g)], "cpu")
    assert both == [fidelity.evaluate(morph, cfg, g), fidelity.evaluate(morph, cfg, fidelity.jittered(g))]
    assert both[0]["fitness"] != both[1]["fitness"]  # the jitter moves the float64 physics


def test_a_lever_prints_its_fidelity_on_fixed_evolved_gaits(tmp_path, capsys):
    import pytest

    from benchmarks import throughput
    from mtran_jax.errors import MtranError

    best = Path(__file__).resolve().parents[1] / "mtran_jax" / "gaits" / "thread_calibrated_best.json"
    common = ["--configs", "two_module", "--pops", "4", "--cpu-pops", "--no-mjx", "--seconds", "0.15"]
    common += ["--fidelity", str(best), "--fidelity-seconds", "1.5"]
    same = throughput.main([*common, "--set", "physics.timestep=0.005"])["fidelity"]  # the default value
    assert same["keeps"] and same["gaits"][0]["median_rel_fitness_change"] == 0.0 and same["gaits"][0]["valid"] == 1
    assert not same["gaits"][0]["own_spread"]["chaotic"]  # the thread's gait is no chaotic one
    euler = throughput.main([*common, "--set", "physics.integrator=euler", "--out", str(tmp_path / "e.json")])
    (f,) = json.loads((tmp_path / "e.json").read_text())["fidelity"]["gaits"]
    assert f == json.loads(json.dumps(euler["fidelity"]["gaits"][0])) and f["configuration"] == "thread"
    assert f["median_rel_fitness_change"] > 0 and math.isfinite(f["median_speed_cm_s"]) and f["backend"] == "cpu"
    assert "fidelity of physics.integrator=euler on 1 thread gaits" in capsys.readouterr().out
    (tmp_path / "bad.json").write_text('{"configuration": "thread"}')
    with pytest.raises(MtranError, match="bad.json: neither a best.json"):
        throughput.main([*common[:-4], "--fidelity", str(tmp_path / "bad.json"), "--set", "physics.integrator=euler"])


def test_device_script_logs_each_steps_exit_code_and_caps_its_limit_by_the_deadline(tmp_path):
    import shutil
    import subprocess

    # a copy in a tree of its own: the script sets up the machine from the folder above it (.whl, .gl)
    (tmp_path / "benchmarks").mkdir()
    script = shutil.copy(Path(__file__).parent.parent / "benchmarks" / "device.sh", tmp_path / "benchmarks")
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    steps_args = ["10:true", "10:false", "1:sleep 5", '99:echo "$PWD" > $OUT/pwd.txt', "99:sleep 60"]
    out = subprocess.run(  # a deadline of 20 s: the host record before the steps may take seconds on a busy machine
        ["bash", script, "20", *steps_args],
        capture_output=True,
        text=True,
        timeout=120,
        env=os.environ | {"OUT": str(out_dir)},
    )
    assert out.returncode == 0, out.stderr
    steps = (out_dir / "steps.txt").read_text().splitlines()
    assert [s.split()[-3] for s in steps] == ["rc=0", "rc=1", "rc=124", "rc=0", "rc=124"]  # 124: timeout cut it
    assert (out_dir / "pwd.txt").read_text().strip() == str(tmp_path)  # steps run in the repository root
    last, call = int(steps[-1].split()[-2]), int(out.stdout.split("call:")[1].split()[0])
    assert 1 <= last <= 19 and call <= 21  # the last step's limit: what the call's deadline left, not its own 99
    assert "call:" in out.stdout and (out_dir / "host.txt").exists()


def test_generation_profile_times_each_part_on_the_cpu_backend(tmp_path):
    """Each part of a generation timed at the run's shape: the evaluation, the GA, the step, the run loop
    (the physics floor is mjx's and warp's only); the loop's generation holds its step."""
    from benchmarks import generation_profile

    out = tmp_path / "p.json"
    args = ["--config", "two_module", "--population", "4", "--seconds", "0.15", "--backend", "cpu"]
    generation_profile.main([*args, "--repeats", "2", "--out", str(out)])
    d = json.loads(out.read_text())
    assert set(d["parts"]) == {"evaluate", "ga", "step", "loop"} and d["backend"] == "cpu"
    assert all(p["steady_s"] > 0 and len(p["runs_s"]) == 2 for p in d["parts"].values())
    assert len(d["parts"]["loop"]["step_s"]) == 2  # the generations after the first, each timed by the run
    assert d["parts"]["loop"]["steady_s"] >= min(d["parts"]["loop"]["step_s"])
    assert d["physics_steps_per_generation"] == 4 * 10 * 3  # 0.15 s of 15 ms steps, 3 physics steps each


LATE_LOADS = """
import json, sys
import jax, warp
warp.config.enable_cpu_blocks = True  # a module variant per block size, as on a GPU
from benchmarks.generation_profile import late_loads
from mtran_jax import settings
from mtran_jax.cli.bench import setup
from mtran_jax.model import genome
from mtran_jax.sim import mjx
cfg = settings.override(settings.defaults(), {"episode.seconds": 0.15})
morph, mjm, ep = setup("two_module", cfg)
built = mjx.build_warp_kernels(mjm, jax.local_devices()[0], mjx.warp_sizes(mjm), strict=True)
late, unspy = late_loads()
pop = genome.population(jax.random.PRNGKey(0), 4, morph.num, cfg)
jax.block_until_ready(mjx.MjxBackend(mjm, ep, impl="warp").evaluate(pop))  # Warp launches as the call runs
print(json.dumps({"built": built, "late": late}), flush=True)
"""


@pytest.mark.slow
def test_the_warp_kernel_build_leaves_no_block_size_to_the_first_launch_as_on_a_gpu():
    """With Warp's block sizes as on a GPU (on the CPU they all resolve to one otherwise), every module
    variant the episode loads was built before it, MJX's own FFI module (kernels only at its first call)
    excepted; a build of Warp's default sizes alone leaves MuJoCo Warp's tiled solver kernels late."""
    import subprocess
    import sys

    root = Path(__file__).parent.parent
    out = subprocess.run([sys.executable, "-c", LATE_LOADS], capture_output=True, text=True, cwd=root, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert any(dim for _, dim in got["built"])  # sizes other than the default were asked and built
    assert {name for name, _ in got["late"]} == {"ffi"}, got["late"]
