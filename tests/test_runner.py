import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from mtran_jax import MtranError, evolve, settings

pytestmark = pytest.mark.slow  # end to end: pytest -m "not slow" leaves these out


def tiny(**kw):
    pairs = {"episode.seconds": 0.6, "ga.population": 8, "ga.generations": 6, "ga.stop_tolerance": 0.0, **kw}
    return settings.override(settings.defaults(), pairs)


def strip(history):
    return [[{k: v for k, v in h.items() if k != "seconds"} for h in run] for run in history]


@pytest.mark.parametrize("backend", ["cpu", "mjx"])
def test_tiny_evolution_raises_the_best_fitness(backend, tmp_path):
    cfg = tiny(**{"ga.generations": 8 if backend == "cpu" else 5})
    r = evolve("two_module", tmp_path / "run", cfg, backend=backend, outputs=False)
    best = [h["best"] for h in r.history[0]]
    assert best[-1] > best[0]
    assert np.all(np.diff(best) >= -1e-4)  # elitism
    lines = (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()
    assert len(lines) == len(best) and {"best", "mean", "std", "length", "width", "loss", "valid", "seconds"} <= set(
        json.loads(lines[0])
    )


def test_resume_equals_uninterrupted_bit_for_bit(tmp_path):
    full = evolve("two_module", tmp_path / "full", tiny(), backend="cpu", outputs=False)
    evolve("two_module", tmp_path / "part", tiny(**{"ga.generations": 3}), backend="cpu", outputs=False)
    resumed = evolve(resume=tmp_path / "part", generations=6, outputs=False)
    assert strip(resumed.history) == strip(full.history)
    for a, b in zip(resumed.best[0]["genome"], full.best[0]["genome"], strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_run_stopped_by_its_time_limit_resumes_to_the_uninterrupted_result(tmp_path, monkeypatch):
    from mtran_jax.run import callbacks, loop, runner

    full = evolve("two_module", tmp_path / "full", tiny(), backend="cpu", outputs=False)

    class Clock:  # every reading of the run's clocks is one second later: a generation takes 1 s
        now = 0.0

        @classmethod
        def time(cls):
            cls.now += 1.0
            return cls.now

    for module in (runner, loop, callbacks):
        monkeypatch.setattr(module, "time", Clock)
    part = evolve("two_module", tmp_path / "part", tiny(), backend="cpu", outputs=False, time_limit=8.5)
    done = len(part.history[0])
    assert 0 < done < 6 and part.stopped == [f"time limit at generation {done}"]
    monkeypatch.undo()
    resumed = evolve(resume=tmp_path / "part", outputs=False)
    assert strip(resumed.history) == strip(full.history)


@pytest.mark.parametrize("limit", [-1, 0, float("nan"), "10", True])
def test_a_time_limit_that_is_no_positive_number_is_refused_before_the_run(tmp_path, limit):
    with pytest.raises(MtranError, match=r"^time_limit .*: expected a positive number of seconds$"):
        evolve("two_module", tmp_path / "r", tiny(), backend="cpu", time_limit=limit)
    assert not (tmp_path / "r").exists()  # it waited out no start-up, and left no folder


def test_an_even_es_population_is_said_to_evaluate_one_fewer(tmp_path):
    for n, said in ((4, "es (es.population 4 evaluates 3: its mean and 1 antithetic pair)"), (5, ", es, ")):
        logs = []
        r = evolve("two_module", None, tiny(**{"es.population": n}), backend="cpu", optimizer="es", log=logs.append)
        assert said in logs[0] and r.history[0][0]["valid"] == {4: 3, 5: 5}[n], logs  # every one valid here


def test_resume_refuses_other_settings_and_out_refuses_overwrite(tmp_path):
    evolve("two_module", tmp_path / "r", tiny(**{"ga.generations": 2}), backend="cpu", outputs=False)
    with pytest.raises(MtranError, match="ga.s_rate"):
        evolve(resume=tmp_path / "r", cfg=tiny(**{"ga.s_rate": 0.5}), outputs=False)
    saved = (tmp_path / "r" / "config.json").read_text()
    with pytest.raises(MtranError, match="--generations 1: the run in .* has done 2 already"):
        evolve(resume=tmp_path / "r", generations=1, outputs=False)
    assert (tmp_path / "r" / "config.json").read_text() == saved  # a refused resume changes nothing
    logs = []
    assert len(evolve(resume=tmp_path / "r", outputs=False, log=logs.append).history[0]) == 2
    assert any("is finished (all 2 generations)" in m for m in logs)
    with pytest.raises(MtranError, match="already holds a run"):
        evolve("two_module", tmp_path / "r", tiny(), backend="cpu", outputs=False)


def test_damaged_latest_checkpoint_falls_back(tmp_path):
    full = evolve("two_module", tmp_path / "full", tiny(), backend="cpu", outputs=False)
    evolve("two_module", tmp_path / "r", tiny(**{"ga.generations": 4}), backend="cpu", outputs=False)
    latest = tmp_path / "r" / "checkpoints" / "4" / "state"
    for f in latest.rglob("*"):
        if f.is_file():
            f.write_bytes(b"garbage")
    logs = []
    resumed = evolve(resume=tmp_path / "r", generations=6, outputs=False, log=logs.append)
    assert any("checkpoint 4" in m and "damaged" in m for m in logs)
    assert any("damaged checkpoints 4 moved to" in m for m in logs)
    assert strip(resumed.history) == strip(full.history)
    aside = tmp_path / "r" / "damaged_checkpoints" / "4" / "state"  # kept, out of the way
    assert all(f.read_bytes() == b"garbage" for f in aside.rglob("*") if f.is_file())
    for f in (tmp_path / "r" / "checkpoints" / "6" / "state").rglob("*"):
        if f.is_file():
            f.write_bytes(b"garbage")
    logs = []  # step 5 was written afresh: the next fall-back stops there, not at 3 again
    evolve(resume=tmp_path / "r", generations=7, outputs=False, log=logs.append)
    assert any("resumed" in m and "at generation 5" in m for m in logs), logs
    assert sorted(p.name for p in (tmp_path / "r" / "damaged_checkpoints").iterdir()) == ["4", "6"]


def test_a_configuration_given_on_resume_is_compared_by_its_layout(tmp_path):
    from mtran_jax.robot import morphology

    path = tmp_path / "robot.json"
    data = morphology.read("two_module") | {"notes": "first notes"}
    path.write_text(json.dumps(data))
    evolve(str(path), tmp_path / "r", tiny(**{"ga.generations": 1}), backend="cpu", outputs=False)
    path.write_text(json.dumps(data | {"notes": "notes of a later version", "name": "renamed"}))
    assert len(evolve(str(path), resume=tmp_path / "r", generations=2, outputs=False).history[0]) == 2
    robot = morphology.load("two_module")  # the same robot as a Morphology, and as its own data (all keys written)
    assert morphology.parse(robot.to_data()) == robot and morphology.layout(robot.to_data()) == morphology.layout(path)
    assert len(evolve(robot, resume=tmp_path / "r", generations=3, outputs=False).history[0]) == 3
    data["modules"][1]["posture"] = [10, 0]
    path.write_text(json.dumps(data))
    with pytest.raises(MtranError, match="the run was made with another configuration than"):
        evolve(str(path), resume=tmp_path / "r", generations=4, outputs=False)


def test_evolve_takes_a_morphology_or_decoded_json(tmp_path):
    from mtran_jax.robot import morphology

    robot = morphology.load("two_module")
    by_name = evolve("two_module", None, tiny(**{"ga.generations": 1}), backend="cpu", outputs=False)
    for given in (robot, robot.to_data(), morphology.read("two_module")):
        r = evolve(given, None, tiny(**{"ga.generations": 1}), backend="cpu", outputs=False)
        assert r.best[0]["fitness"] == by_name.best[0]["fitness"]
    with pytest.raises(MtranError, match="a configuration is a preset name, a file, decoded JSON or a Morphology"):
        evolve(5, None, tiny(), backend="cpu")
    with pytest.raises(MtranError, match="optimizer 'cma': not one of ga, es"):  # was a KeyError
        evolve(robot, tmp_path / "o", tiny(), backend="cpu", optimizer="cma")
    assert not (tmp_path / "o").exists()
    for p in morphology.preset_names():  # every shipped structure survives its way through JSON
        assert morphology.parse(json.loads(json.dumps(morphology.load(p).to_data()))) == morphology.load(p)


def test_resume_without_a_usable_checkpoint_says_so(tmp_path):
    evolve("two_module", tmp_path / "r", tiny(**{"ga.generations": 2}), backend="cpu", outputs=False)
    ckpts = tmp_path / "r" / "checkpoints"
    for f in ckpts.rglob("*"):
        if f.is_file():
            f.write_bytes(b"garbage")
    with pytest.raises(MtranError, match=r"checkpoints: no readable checkpoint: 2 \(\w+\), 1 \(\w+\) damaged$"):
        evolve(resume=tmp_path / "r", outputs=False)
    shutil.rmtree(ckpts)
    ckpts.write_text("not a folder")
    with pytest.raises(MtranError, match="checkpoints: a file, not a folder of checkpoints"):
        evolve(resume=tmp_path / "r", outputs=False)
    ckpts.unlink()  # stopped before its first checkpoint: it starts again, and says so
    logs = []
    again = evolve(resume=tmp_path / "r", outputs=False, log=logs.append)
    assert any("has no checkpoint yet; the run starts again" in m for m in logs) and len(again.history[0]) == 2


def test_sigkill_then_resume(tmp_path):
    out = tmp_path / "k"
    code = (
        "from mtran_jax import evolve, settings\n"
        "cfg = settings.override(settings.defaults(), {'episode.seconds': 0.6, 'ga.population': 8,"
        " 'ga.generations': 200, 'ga.stop_tolerance': 0.0})\n"
        f"evolve('two_module', {str(out)!r}, cfg, backend='cpu', outputs=False)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], env=os.environ.copy())
    deadline = time.time() + 120
    while time.time() < deadline:
        ck = out / "checkpoints"
        if ck.exists() and len([d for d in ck.iterdir() if d.name.isdigit()]) >= 2:
            break
        time.sleep(0.2)
    p.send_signal(signal.SIGKILL)
    p.wait()
    r = evolve(
        resume=out,
        generations=int(max(int(d.name) for d in (out / "checkpoints").iterdir() if d.name.isdigit())) + 2,
        outputs=False,
    )
    gens = [h["generation"] for h in r.history[0]]
    assert gens == list(range(1, len(gens) + 1))


def test_two_seed_batch_equals_single_runs_on_cpu(tmp_path):
    both = evolve(
        "two_module", tmp_path / "b", tiny(**{"ga.generations": 3}), seeds=[0, 1], backend="cpu", outputs=False
    )
    one = evolve(
        "two_module", tmp_path / "s1", tiny(**{"ga.generations": 3, "run.seed": 1}), backend="cpu", outputs=False
    )
    assert strip([both.history[1]]) == strip(one.history)
    assert (tmp_path / "b" / "seed_0" / "metrics.jsonl").exists() and (
        tmp_path / "b" / "seed_1" / "metrics.jsonl"
    ).exists()
    # the same batch read back as named fields, as a script would
    from mtran_jax.run import runs

    run = runs.load(tmp_path / "b")
    assert run.seeds == [0, 1] and run.generation == 3 and run.optimizer == "ga" and run.backend == "cpu"
    assert strip(run.history) == strip(both.history) and run.best == [None, None]  # outputs=False: no best.json
    assert np.array_equal(run.best_fitness, [b["fitness"] for b in both.best])
    assert np.array_equal(run.best_genomes.weights[1], both.best[1]["genome"].weights)
    pop = run.population(1)
    assert pop.weights.shape == (8, 4, 4) and pop.init.shape == (8, 4, 4)
    with pytest.raises(MtranError, match=r"seed index 2: .* has 2 seed\(s\), \[0, 1\]"):
        run.population(2)
    assert run.settings["ga"]["population"] == 8 and run.state.key.shape == (2, 2)
    with pytest.raises(MtranError, match="config.json is not one a run wrote"):
        (tmp_path / "x").mkdir()
        (tmp_path / "x" / "config.json").write_text("[]")
        runs.load(tmp_path / "x")
    with pytest.raises(MtranError, match=f"one seed of the batch {tmp_path / 'b'}, which holds the run"):
        runs.load(tmp_path / "b" / "seed_1")


def test_outputs_of_a_finished_run(tmp_path):
    evolve("two_module", tmp_path / "o", tiny(**{"ga.generations": 2}), backend="cpu")
    for f in ("best.json", "fitness.png", "playback.csv", "gait.png", "config.json"):
        assert (tmp_path / "o" / f).exists(), f
    head = (tmp_path / "o" / "playback.csv").read_text().splitlines()
    assert head[0] == "time_s,m0_j0,m0_j1,m1_j0,m1_j1" and head[1].startswith("0.015,")
    best = json.loads((tmp_path / "o" / "best.json").read_text())
    assert len(best["genome"]["weights"]) == 4 and "settings" in best
    shutil.rmtree(tmp_path / "o")


def test_stop_when_the_mean_fitness_is_constant():
    from mtran_jax.run.loop import converged

    tol, window = 1e-3, 10  # the defaults: 0.1% over a window of 10 generations
    flat = [{"mean": 100.0 + 0.01 * (i % 2)} for i in range(12)]
    rising = [{"mean": 100.0 + i} for i in range(12)]
    assert converged(flat, tol, window) and not converged(rising, tol, window) and not converged(flat[:9], tol, window)
    assert not converged(flat, 0.0, window)


def test_a_run_stops_on_the_criterion_and_can_be_extended(tmp_path):
    cfg = tiny(**{"ga.stop_tolerance": 100.0, "ga.stop_window": 2})
    said = []
    r = evolve("two_module", tmp_path / "s", cfg, backend="cpu", outputs=False, log=said.append)
    assert len(r.history[0]) == 2 and r.stopped[0] == "mean fitness constant at generation 2"
    assert "seed 0: mean fitness constant at generation 2, the stop rule" in said[-1]  # said, not silent
    again = evolve(resume=tmp_path / "s", outputs=False)  # resumed as it was: it stays stopped
    assert [h["generation"] for h in again.history[0]] == [1, 2]
    assert again.stopped == r.stopped  # the reason is kept in the checkpoint
    more = evolve(resume=tmp_path / "s", generations=3, outputs=False)
    assert [h["generation"] for h in more.history[0]] == [1, 2, 3]


def test_runs_of_an_older_version_resume_and_a_refused_resume_changes_nothing(tmp_path, monkeypatch):
    from mtran_jax.run import runner

    full = evolve("two_module", tmp_path / "full", tiny(**{"ga.generations": 4}), backend="cpu", outputs=False)
    # a version whose checkpoints carry the hash of every setting, and which lacked es.population
    real = runner.identity

    def old_identity(frozen, legacy=False):
        settings = {
            ns: {k: v for k, v in d.items() if (ns, k) != ("es", "population")} for ns, d in frozen["settings"].items()
        }
        return real(frozen | {"settings": settings}, legacy=True)

    monkeypatch.setattr(runner, "identity", old_identity)
    evolve("two_module", tmp_path / "old", tiny(**{"ga.generations": 2}), backend="cpu", outputs=False)
    monkeypatch.undo()
    config = tmp_path / "old" / "config.json"
    frozen = json.loads(config.read_text())
    del frozen["settings"]["es"]["population"]
    config.write_text(json.dumps(frozen))
    resumed = evolve(resume=tmp_path / "old", generations=4, outputs=False)
    assert strip(resumed.history) == strip(full.history)
    # an edit that matters is refused, and the folder is left as it was
    frozen = json.loads(config.read_text())
    frozen["settings"]["cpg"]["k"] = 7.0
    config.write_text(json.dumps(frozen))
    before = config.read_text()
    with pytest.raises(MtranError, match="belong to another run, or config.json was edited"):
        evolve(resume=tmp_path / "old", generations=5, outputs=False)
    assert config.read_text() == before


def test_progress_is_a_bar_on_a_terminal_and_lines_in_a_log(monkeypatch):
    import io
    import types

    from mtran_jax.run import callbacks

    class Tty(io.StringIO):
        def isatty(self):
            return True

    for stream, tty in ((io.StringIO(), False), (Tty(), True)):
        monkeypatch.setattr(sys, "stderr", stream)
        bar = callbacks.Progress(2)
        for gen in (1, 2):
            row = {"best": 1.5, "mean": 1.0, "valid": 4}
            bar.after(types.SimpleNamespace(generation=gen, history=[[row] * gen]), {})
        bar.stopping(None)
        text = stream.getvalue()
        assert ("\r" in text) is tty and text.count("\n") == (1 if tty else 2) and "gen 2/2" in text
        assert "ETA     ?s" in text.split("gen 2/2")[0] and "ETA     0s" in text.split("gen 2/2")[1]


def _events(folder):
    """The scalars of the TensorBoard event files in ``folder``: {tag: {step: value}} (TFRecord frames
    of tensorboardX's own Event protobufs)."""
    import struct

    from tensorboardX.proto import event_pb2

    out = {}
    for f in sorted(folder.glob("events.out.tfevents.*")):
        data, i = f.read_bytes(), 0
        while i < len(data):
            (n,) = struct.unpack("<Q", data[i : i + 8])
            ev = event_pb2.Event.FromString(data[i + 12 : i + 12 + n])
            i += 12 + n + 4
            for v in ev.summary.value:
                out.setdefault(v.tag, {})[ev.step] = v.simple_value
    return out


def test_log_tensorboard_writes_each_seeds_curves_that_a_reader_parses_back(tmp_path):
    import math

    from mtran_jax.run import folder as runfolder
    from mtran_jax.run import live, runner

    tiny = {"episode.seconds": 0.15, "ga.population": 4, "ga.generations": 3, "ga.stop_tolerance": 0.0}
    cfg = settings.override(settings.defaults(), tiny)
    kw = {"seeds": [4, 7], "backend": "cpu", "outputs": False, "live": ("tensorboard",)}
    res = runner.evolve("two_module", tmp_path / "r", cfg, **kw)
    for r, seed in enumerate([4, 7]):
        ev = _events(tmp_path / "r" / f"seed_{seed}" / "tensorboard")
        rows = runfolder.read_history(tmp_path / "r" / f"seed_{seed}" / "metrics.jsonl")
        assert rows == res.history[r] and len(rows) == 3
        for key in ("best", "mean", "speed", "frequency", "length", "width", "loss"):
            tag = live.TAGS[key]
            want = {row["generation"]: row[key] for row in rows if math.isfinite(row[key])}
            assert ev[tag] == pytest.approx(want, rel=1e-6), tag  # float32 in the events
    for f in live.folders(tmp_path / "r", [4, 7]):
        (f / "events.out.tfevents.0.earlier").write_bytes(b"")  # as an earlier run's
    runner.evolve("two_module", tmp_path / "r", cfg, **kw, force=True)  # --force replaces the curves too
    assert not list((tmp_path / "r").glob("seed_*/tensorboard/*.earlier"))
    with pytest.raises(MtranError, match="--log tensorboard: writes beside metrics.jsonl"):
        runner.evolve("two_module", None, cfg, backend="cpu", live=("tensorboard",))


@pytest.mark.parametrize("strategy", ["evosax:CMA_ES", "evosax:PSO"])
def test_an_evosax_strategy_checkpoints_resumes_exactly_and_batches_seeds_as_alone(tmp_path, strategy):
    cfg = tiny(**{"evosax.population": 8, "ga.generations": 4})
    full = evolve("two_module", tmp_path / "full", cfg, seeds=[3, 5], backend="cpu", optimizer=strategy, outputs=False)
    part = evolve(
        "two_module", tmp_path / "part", tiny(**{"evosax.population": 8, "ga.generations": 2}),
        seeds=[3, 5], backend="cpu", optimizer=strategy, outputs=False,
    )  # fmt: skip
    assert len(part.history[0]) == 2
    resumed = evolve(resume=tmp_path / "part", generations=4, outputs=False)
    assert strip(resumed.history) == strip(full.history)
    assert [b["fitness"] for b in resumed.best] == [b["fitness"] for b in full.best]
    alone = evolve("two_module", None, cfg, seeds=[5], backend="cpu", optimizer=strategy, outputs=False)
    a, b = strip(alone.history)[0], strip(full.history)[1]  # seed 5 in the batch as alone: its stream
    assert a[0] == b[0]  # the same first population, bitwise
    if "PSO" in strategy:  # elementwise updates: bitwise as alone
        assert a == b
    else:  # CMA-ES's batched linear algebra rounds otherwise: the next generation agrees to float32 (design.md)
        assert a[1]["best"] == pytest.approx(b[1]["best"], rel=1e-5)
    from mtran_jax.run import runs

    assert runs.load(tmp_path / "part").optimizer == strategy


def test_evosax_names_islands_and_a_missing_extra_are_one_line(tmp_path, monkeypatch):
    with pytest.raises(MtranError, match=r"evosax:CMA_E: not an evosax strategy \(did you mean evosax:CMA_ES\?"):
        evolve("two_module", tmp_path / "a", tiny(), backend="cpu", optimizer="evosax:CMA_E")
    with pytest.raises(MtranError, match="expected evosax:NAME"):
        evolve("two_module", tmp_path / "a", tiny(**{"run.optimizer": "evosax:1 x"}), backend="cpu")
    with pytest.raises(MtranError, match="the evosax:SNES optimizer has no population to migrate"):
        evolve("two_module", tmp_path / "a", tiny(**{"island.interval": 2}), seeds=[0, 1], backend="cpu",
               optimizer="evosax:SNES")  # fmt: skip
    monkeypatch.setitem(sys.modules, "evosax.algorithms", None)  # as without the extra
    with pytest.raises(MtranError, match=r'needs evosax: pip install -e "\.\[evosax\]"'):
        evolve("two_module", tmp_path / "a", tiny(), backend="cpu", optimizer="evosax:SNES")
    assert not (tmp_path / "a").exists()


def test_a_run_reports_its_best_gaits_robustness_in_best_json_the_closing_line_and_compare(tmp_path):
    from mtran_jax.run import compare, runner

    cfg = tiny(**{"ga.generations": 2, "robustness.worlds": 6, "robustness.chaos": 2})
    logs = []
    res = runner.evolve("two_module", tmp_path / "r", cfg, seeds=[0, 1], backend="cpu", video=False, log=logs.append)
    for r, seed in enumerate([0, 1]):
        rec = json.loads((tmp_path / "r" / f"seed_{seed}" / "best.json").read_text())["robustness"]
        assert rec == res.best[r]["robustness"] and rec["worlds"] == 6 and rec["chaos"]["draws"] == 2
        assert rec["nominal"] == pytest.approx(res.best[r]["fitness"], rel=1e-6)  # the best, re-evaluated (cpu)
        assert any(line.startswith(f"seed {seed}: robustness: median over 6 fresh worlds") for line in logs)
        assert rec["median_interval"]["coverage"] == 0.9688  # 6 worlds: their lowest to their highest
        assert rec["push"] == {"force": 10.0, "accel": 12.5, "mass": 0.8}  # the fixed 10 N on two 0.4 kg modules
    assert sum("failed, a push of 10 N = 12.5 m/s^2 on 0.8 kg)" in line for line in logs) == 2
    from mtran_jax import settings
    from mtran_jax.analysis import robustness

    by_mass = settings.override(cfg, {"perturb.push_force": 0, "perturb.push_accel": 2.8})
    assert robustness.push_of(by_mass, 0.8) == {"force": 2.24, "accel": 2.8, "mass": 0.8}
    no_push = robustness.push_of(settings.override(cfg, {"perturb.push_force": 0}), 0.8)
    assert no_push["force"] == 0 and ", no push)" in robustness.line(dict(res.best[0]["robustness"], push=no_push))
    rows = compare.compare([tmp_path / "r"], tmp_path / "c")["runs"]
    assert [x["robust_median"] for x in rows] == [b["robustness"]["median"] for b in res.best]
    for x, b in zip(rows, res.best, strict=True):  # the interval as shares of nominal, in the table as well
        iv, nominal = b["robustness"]["median_interval"], b["robustness"]["nominal"]
        assert x["robust_share_interval"] == [iv["low"] / nominal, iv["high"] / nominal]
        lo, hi = (f"{100 * v / nominal:.0f}" for v in (iv["low"], iv["high"]))
        assert f"{100 * x['robust_share']:.0f}%; {lo}-{hi}%)" in (tmp_path / "c" / "compare.md").read_text()
    off = runner.evolve("two_module", tmp_path / "o", tiny(**{"ga.generations": 1, "robustness.worlds": 0,
                        "robustness.chaos": 0}), backend="cpu", video=False)  # fmt: skip
    assert "robustness" not in off.best[0]
    assert json.loads((tmp_path / "o" / "best.json").read_text())["robustness"] is None


def test_selection_on_validation_worlds_picks_the_best_score_records_it_and_resumes_the_same(tmp_path):
    import jax

    from mtran_jax.analysis import select
    from mtran_jax.run import runner, runs
    from mtran_jax.sim import worlds

    cfg = tiny(**{"ga.generations": 2, "fitness.replicas": 2, "robustness.worlds": 0, "robustness.chaos": 0,
                  "robustness.select": 4, "robustness.select_worlds": 3})  # fmt: skip
    logs = []
    res = runner.evolve("two_module", tmp_path / "r", cfg, seeds=[0, 1], backend="cpu", video=False, log=logs.append)
    run = runs.load(tmp_path / "r")
    cands = select.candidates(run.best_genomes, run.state.population, 4)
    sim = runner.make_backend("cpu", *_model_and_episode(run))
    again = select.scores(sim, cands, [0, 1], run.settings, sim.mjm, sim.ep)  # judged again, from outside the run
    rng = worlds.ranges(run.settings.perturb, run.settings.episode.control_dt, worlds.structure_mass(sim.mjm))
    for r, seed in enumerate([0, 1]):  # and apart: each candidate alone on worlds drawn here, the plain mean
        key = jax.random.fold_in(jax.random.PRNGKey(select.KEY), seed)
        own = jax.vmap(lambda k: worlds.draw(k, rng, sim.ep.num, sim.mjm.nbody, sim.ep.n_ctrl))
        own = own(jax.random.split(key, 3))
        for i in range(4):
            g = jax.tree.map(lambda x, r=r, i=i: np.broadcast_to(np.asarray(x)[r, i], (1, 3) + x.shape[2:]), cands)
            fit = np.asarray(jax.device_get(sim.evaluate(g, jax.tree.map(lambda x: x[None], own)).fitness))
            assert np.isclose(again[r, i], fit.mean(), rtol=1e-6), (seed, i, again[r, i], fit)
    sim.close()
    for r, seed in enumerate([0, 1]):
        doc = json.loads((tmp_path / "r" / f"seed_{seed}" / "best.json").read_text())
        rec = doc["selection"]
        assert rec["scores"] == [float(x) for x in again[r]] and rec["chosen"] == int(np.argmax(again[r]))
        assert doc["fitness"] == rec["scores"][rec["chosen"]] == res.best[r]["fitness"]
        assert "over 3 validation worlds" in doc["fitness_of"]
        assert rec["best_so_far_fitness"] == float(run.best_fitness[r])  # the checkpoint keeps the best so far
        chosen = jax.tree.map(lambda x, r=r, i=rec["chosen"]: np.asarray(x[r, i]), cands)
        assert np.array_equal(np.asarray(res.best[r]["genome"].weights), chosen.weights)
        assert any(line.startswith(f"seed {seed}: selection: ") for line in logs)
    resumed = runner.evolve(resume=tmp_path / "r", outputs=False)  # nothing left to run: chooses again, the same
    timeless = lambda best: [{k: v for k, v in b["selection"].items() if k != "seconds"} for b in best]  # noqa: E731
    assert timeless(resumed.best) == timeless(res.best)
    off = runner.evolve("two_module", tmp_path / "o", tiny(**{"ga.generations": 1, "robustness.worlds": 0,
                        "robustness.chaos": 0}), backend="cpu", video=False)  # fmt: skip
    assert "selection" not in off.best[0]
    assert json.loads((tmp_path / "o" / "best.json").read_text())["selection"] is None
    from mtran_jax.analysis import report  # asked for but not made (several processes): not a validation score

    assert "validation" not in report._fitness_of(cfg, selected=False)
    with pytest.raises(MtranError, match="robustness.select_worlds"):
        settings.override(settings.defaults(), {"robustness.select_worlds": 0})


def _model_and_episode(run):
    from mtran_jax.model import episode
    from mtran_jax.robot import mjcf, morphology

    morph = morphology.parse(run.configuration, "run")
    mjm = mjcf.build_model(morph, run.settings, connection_sensors=False)
    return mjm, episode.make_episode(mjm, morph, run.settings)


def test_selection_candidates_are_distinct_padded_with_the_best_and_its_worlds_are_its_own():
    import jax

    from mtran_jax.analysis import robustness, select
    from mtran_jax.model.genome import Genome
    from mtran_jax.sim import worlds

    w = np.arange(2 * 5 * 4, dtype=np.int8).reshape(2, 5, 2, 2) % 3 - 1
    pop = Genome(w, np.zeros((2, 5, 2, 4), np.float32), None)
    pop.weights[0, 1:] = pop.weights[0, 0]  # run 0: a converged population, one genome five times
    best = jax.tree.map(lambda x: x[:, 0].copy(), pop)
    c = select.candidates(best, pop, 3)
    assert c.weights.shape == (2, 3, 2, 2)
    assert np.array_equal(c.weights[0], np.stack([best.weights[0]] * 3))  # nothing new: the best, padded
    assert np.array_equal(c.weights[1], pop.weights[1, :3])  # the best, then the next two distinct members
    assert select.candidates(best, None, 3).weights.shape == (2, 1, 2, 2)  # no population: the best alone
    t = tiny(**{"robustness.select_worlds": 4, "robustness.worlds": 4})
    own = select.validation_worlds(t, 0, 2, 3, 40, 0.8).friction
    r = worlds.ranges(t.perturb, t.episode.control_dt, 0.8)
    fresh = robustness.batch(jax.tree.map(lambda x: x[:1, 0], pop), [0], t, 3, 40, 0.8)[1].friction[0, 1:5]
    replica = worlds.for_generation(jax.random.PRNGKey(0), r, 4, 2, 3, 40).friction
    assert not np.allclose(own, fresh) and not np.allclose(own, replica)


def test_a_run_of_a_version_without_a_namespace_resumes(tmp_path):
    """A version that adds a namespace (evosax, robustness) keeps every earlier run's identity: its
    config.json lacks the namespace, its checkpoints resume."""
    from mtran_jax.run import runner

    out = tmp_path / "r"
    full = evolve("two_module", tmp_path / "full", tiny(**{"ga.generations": 3}), backend="cpu", outputs=False)
    evolve("two_module", out, tiny(**{"ga.generations": 2}), backend="cpu", outputs=False)
    doc = json.loads((out / "config.json").read_text())
    for ns in ("evosax", "robustness"):
        del doc["settings"][ns]
    (out / "config.json").write_text(json.dumps(doc))
    assert runner.identity(doc) == runner.identity(doc | {"settings": settings.load(saved=doc["settings"])})
    resumed = evolve(resume=out, generations=3, outputs=False)
    assert strip(resumed.history) == strip(full.history)


def test_a_run_started_from_python_takes_a_second_ctrl_c_as_a_keyboard_interrupt(tmp_path):
    """The process is the caller's: evolve's own handler never ends it (the command's does, at once)."""
    import threading

    from mtran_jax.run import signals

    sig = signals.Signals(hard=False)
    raised = []
    try:
        try:  # the first only sets the flag; the second raises in the main thread
            for _ in range(2):
                threading.Timer(0.0, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
                time.sleep(2)
        except KeyboardInterrupt:
            raised.append(sig._handled)
        assert raised == [2] and sig.got == signal.SIGINT
    finally:
        sig.restore()
