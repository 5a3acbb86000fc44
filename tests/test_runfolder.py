"""Run folders: --force removes only what a run wrote, foreign folders are refused, one process owns
a folder at a time (stale locks taken over)."""

import json
import os
import re

import pytest

from mtran_jax import settings
from mtran_jax.errors import MtranError
from mtran_jax.run import folder as runfolder
from mtran_jax.run import runner

pytestmark = [pytest.mark.hostile, pytest.mark.slow]
TINY = {"episode.seconds": 0.15, "ga.population": 4, "ga.generations": 1}


def tiny_run(out, force=False):
    cfg = settings.override(settings.defaults(), TINY)
    return runner.evolve("two_module", out, cfg, backend="cpu", force=force, outputs=False)


def test_force_never_deletes_a_users_folder(tmp_path):
    (tmp_path / "config.json").write_text('{"mine": true}')
    (tmp_path / "notes.txt").write_text("my notes")
    for force in (False, True):
        with pytest.raises(MtranError, match="not a run's"):
            runfolder.prepare(tmp_path, force)
    assert (tmp_path / "notes.txt").read_text() == "my notes" and (tmp_path / "config.json").exists()


def test_force_replaces_a_run_and_keeps_the_users_files(tmp_path):
    out = tmp_path / "r"
    tiny_run(out)
    (out / "notes.txt").write_text("mine")
    with pytest.raises(MtranError, match="already holds a run"):
        tiny_run(out)
    tiny_run(out, force=True)
    assert (out / "notes.txt").read_text() == "mine" and runfolder.is_run(out)
    assert not (out / runfolder.LOCK).exists()  # released at the end


def test_checkpoints_without_a_run_are_not_adopted_nor_removed(tmp_path):
    (tmp_path / "checkpoints" / "3").mkdir(parents=True)
    for force in (False, True):
        with pytest.raises(MtranError, match=r"is not empty and holds no run \(checkpoints/\)"):
            runfolder.prepare(tmp_path, force)
    assert (tmp_path / "checkpoints" / "3").is_dir()


def test_a_folder_a_start_left_empty_is_taken_and_one_of_a_users_files_never(tmp_path):
    """What a start that stopped early leaves (an empty checkpoints/ folder) is taken; a folder that
    holds files named like a run's output but no config.json is refused, with or without --force,
    and its files stay as they were."""
    (tmp_path / "a" / "checkpoints").mkdir(parents=True)
    runfolder.prepare(tmp_path / "a", False)
    mine = tmp_path / "b"
    mine.mkdir()
    (mine / "metrics.jsonl").write_text("my own numbers")
    (mine / "fitness.png").write_bytes(b"my picture")
    for force in (False, True):
        with pytest.raises(MtranError, match=r"b is not empty and holds no run \(fitness.png, metrics.jsonl\)"):
            tiny_run(mine, force)
    assert (mine / "metrics.jsonl").read_text() == "my own numbers" and sorted(os.listdir(mine)) == [
        "fitness.png",
        "metrics.jsonl",
    ]


@pytest.mark.parametrize("what", ["link", "a users file in a seed folder", "a folder for a file"])
def test_force_checks_all_it_would_delete_first_and_then_deletes_all_or_nothing(tmp_path, what):
    out = tmp_path / "r"
    tiny_run(out)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_text("mine")
    if what == "link":
        import shutil

        shutil.rmtree(out / "checkpoints")
        (out / "checkpoints").symlink_to(elsewhere)
        said = "checkpoints is a link"
    elif what == "a users file in a seed folder":
        (out / "seed_3").mkdir()
        (out / "seed_3" / "notes.txt").write_text("mine")
        said = r"seed_3 holds files no run wrote \(notes.txt\)"
    else:
        (out / "gait.png").mkdir()
        said = "gait.png is not a file"
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    with pytest.raises(MtranError, match=f"--force .*{said}.*; nothing was removed"):
        tiny_run(out, force=True)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    assert (elsewhere / "keep.txt").read_text() == "mine"


def test_one_process_owns_a_folder_and_stale_locks_are_taken_over(tmp_path):
    import socket

    lock = tmp_path / runfolder.LOCK
    lock.write_text(json.dumps({"pid": os.getppid(), "host": socket.gethostname()}))  # a live process
    with pytest.raises(MtranError, match="in use by process"):
        tiny_run(tmp_path)
    lock.write_text(json.dumps({"pid": 2**22 + 12345, "host": socket.gethostname()}))  # no such process
    tiny_run(tmp_path)
    assert runfolder.is_run(tmp_path) and not lock.exists()


def test_a_file_as_the_output_folder_is_one_line(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(MtranError, match="a file, not a folder"):
        tiny_run(tmp_path / "f")


def test_an_edited_config_json_is_refused_on_resume(tmp_path):
    out = tmp_path / "r"
    tiny_run(out)
    doc = json.loads((out / "config.json").read_text())
    doc["settings"]["cpg"]["k"] = 9.0  # a hand edit that would silently change the result
    (out / "config.json").write_text(json.dumps(doc))
    with pytest.raises(MtranError, match="config.json was edited"):
        runner.evolve(resume=out, generations=2, outputs=False)


def test_a_damaged_config_json_is_named_on_resume_and_the_checkpoints_stay(tmp_path):
    out = tmp_path / "r"
    tiny_run(out)
    kept = sorted(p.name for p in (out / "checkpoints").iterdir())
    text = (out / "config.json").read_text()
    (out / "config.json").write_text(text[:40])  # cut short, e.g. by a full disk outside the run
    with pytest.raises(MtranError, match=r"--resume .*r: config.json is damaged \(not JSON "):
        runner.evolve(resume=out, generations=2, outputs=False)
    (out / "config.json").write_text('{"configuration": "two_module"}')
    with pytest.raises(
        MtranError, match="config.json is not one a run wrote \\(no backend, optimizer, seeds, settings\\)"
    ):
        runner.evolve(resume=out, generations=2, outputs=False)
    with pytest.raises(MtranError, match="not a run folder \\(no config.json\\)"):
        runner.evolve(resume=tmp_path / "none", generations=2, outputs=False)
    from mtran_jax.run import runs

    bad = [
        ({"future_key": 3}, "setting ga.future_key: not a setting of this version"),
        ({"population": "many"}, "setting ga.population: expected an integer, got 'many'"),
    ]
    for change, said in bad:
        doc = json.loads(text)
        doc["settings"]["ga"] |= change  # a newer version's run, or a hand edit
        (out / "config.json").write_text(json.dumps(doc))
        with pytest.raises(MtranError, match=re.escape(f"--resume {out}: config.json: {said}")):
            runner.evolve(resume=out, generations=2, outputs=False)
        with pytest.raises(MtranError, match=re.escape(f"{out / 'config.json'}: {said}")):
            runs.load(out)
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == kept


def test_sigterm_stops_at_a_generation_boundary_with_a_checkpoint_and_a_resume_line(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "r"
    args = ["evolve", "two_module", "--backend", "cpu", "--population", "4", "--generations", "500"]
    args += ["--seconds", "0.15", "--out", str(out), "--quiet"]
    p = subprocess.Popen([sys.executable, "-m", "mtran_jax.cli", *args], stderr=subprocess.PIPE, text=True)
    metrics = out / "metrics.jsonl"
    t0 = time.time()
    while (not metrics.exists() or len(metrics.read_text().splitlines()) < 2) and time.time() - t0 < 300:
        time.sleep(0.2)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err[-600:]
    assert f"resume with mtran evolve --resume {out}" in err.strip().splitlines()[-1]
    done = len(metrics.read_text().splitlines())
    assert done < 500 and not (out / runfolder.LOCK).exists()
    res = runner.evolve(resume=out, generations=done + 1, outputs=False)
    assert [h["generation"] for h in res.history[0]] == list(range(1, done + 2))


def _start_and_signal(args, log, after: float, sig=None, then=None):
    """``mtran ARGS`` with its stderr in ``log``; ``after`` seconds after the tool's own code first runs
    (``_startup``'s import, seen through Python's import-time log, whatever the machine's load), send
    ``sig``, then (``then`` seconds later) a second one. Returns (status, stderr without the import log)."""
    import signal
    import subprocess
    import sys
    import time

    env = os.environ | {"PYTHONPROFILEIMPORTTIME": "1"}
    with open(log, "w") as err:
        p = subprocess.Popen([sys.executable, "-m", "mtran_jax.cli", *args], stderr=err, env=env)
        t0 = time.time()
        while "mtran_jax._startup" not in log.read_text() and p.poll() is None and time.time() - t0 < 120:
            time.sleep(0.005)
        time.sleep(after)
        p.send_signal(sig or signal.SIGINT)
        if then is not None:
            time.sleep(then)
            p.send_signal(sig or signal.SIGINT)
        p.wait(timeout=300)
    lines = [x for x in log.read_text().splitlines() if not x.startswith("import time:")]
    return p.returncode, "\n".join(lines)


@pytest.mark.parametrize("after", [0.0, 0.05, 0.3, 1.0, 3.0])
def test_ctrl_c_during_start_up_is_one_line_and_leaves_a_folder_to_resume_or_none(tmp_path, after):
    """Whatever the moment from the tool's first line of code on (its imports, JAX loading, the model,
    the first compile), one line, 130. Python's own start-up before it (the site module) is Python's."""
    out = tmp_path / "r"
    args = ["evolve", "two_module", "--backend", "mjx", "--population", "4", "--generations", "500"]
    args += ["--seconds", "0.15", "--out", str(out), "--quiet"]
    code, err = _start_and_signal(args, tmp_path / "err", after)
    last = err.strip().splitlines()[-1]
    assert code == 130 and "Traceback" not in err, err[-800:]
    if (out / "config.json").exists():
        assert last.endswith(f"resume with mtran evolve --resume {out}"), last
    else:
        assert last == "mtran evolve: interrupted: run the same command again" and not out.exists(), last
    assert not (out / runfolder.LOCK).exists()


def test_a_signal_is_acknowledged_at_once_and_a_second_stops_at_once_and_resumes(tmp_path):
    """Mid-run, the first signal is said within a second although a generation is running; a second
    one ends the process with the resume line (shell-quoted), the lock released; the resume goes on."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "a run"
    args = ["evolve", "two_module", "--backend", "cpu", "--population", "4", "--generations", "500"]
    args += ["--seconds", "0.15", "--out", str(out), "--quiet", "--set", "ga.stop_tolerance=0"]
    log = tmp_path / "err"
    with open(log, "w") as err:
        p = subprocess.Popen([sys.executable, "-m", "mtran_jax.cli", *args], stderr=err)
        t0 = time.time()
        while not (out / "checkpoints" / "2").exists() and time.time() - t0 < 300:
            time.sleep(0.05)
        p.send_signal(signal.SIGTERM)
        t0 = time.time()
        while "SIGTERM: stopping" not in log.read_text() and time.time() - t0 < 30:
            time.sleep(0.01)
        said = time.time() - t0
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=120)
    lines = log.read_text().strip().splitlines()
    assert p.returncode == 130 and "Traceback" not in log.read_text(), lines
    assert said < 5 and any("SIGTERM: stopping at the next generation boundary" in x for x in lines), lines
    assert lines[-1] in (
        f"mtran evolve: stopped at once: resume with mtran evolve --resume '{out}'",  # the second came first
        f"mtran evolve: stopped by a signal at generation {len((out / 'metrics.jsonl').read_text().splitlines())}: "
        f"resume with mtran evolve --resume '{out}'",
    ), lines[-1]
    assert not (out / runfolder.LOCK).exists()
    # where it stopped depends on how fast this machine ran the generations before the signal landed
    done = len((out / "metrics.jsonl").read_text().splitlines())
    res = runner.evolve(resume=out, generations=done + 1, outputs=False)
    assert done >= 2 and [h["generation"] for h in res.history[0]] == list(range(1, done + 2))


def test_a_settings_file_that_is_a_fifo_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / "settings.json"
    os.mkfifo(fifo)
    with pytest.raises(MtranError, match=re.escape(f"{fifo}: not a regular file")):
        settings.from_file(fifo)
    out = tmp_path / "r"
    tiny_run(out)
    (out / "config.json").unlink()
    os.mkfifo(out / "config.json")  # a run folder whose config.json blocks: refused, not read
    with pytest.raises(MtranError, match="config.json: not a regular file"):
        runner.evolve(resume=out, generations=2, outputs=False)


@pytest.mark.parametrize(
    "text", ['{"pid": "x", "host": "h"}', '{"pid": 99999999999999, "host": "h"}', '{"host": "h"}', "pid 12", ""]
)
def test_a_damaged_lock_is_refused_in_one_line_naming_it(tmp_path, text):
    (tmp_path / runfolder.LOCK).write_text(text)
    with pytest.raises(MtranError, match=re.escape(f"{tmp_path / runfolder.LOCK}: a damaged lock")):
        runfolder.Lock(tmp_path)
    assert (tmp_path / runfolder.LOCK).read_text() == text


def test_a_full_disk_is_one_line_and_the_last_checkpoint_resumes(tmp_path, monkeypatch):
    import errno

    cfg = settings.override(
        settings.defaults(),
        {"episode.seconds": 0.3, "ga.population": 4, "ga.generations": 4, "ga.stop_tolerance": 0.0},
    )
    full = runner.evolve("two_module", tmp_path / "full", cfg, backend="cpu", outputs=False)
    from pathlib import Path

    real, writes = Path.write_text, []

    def full_disk(self, text, *args, **kwargs):  # the disk fills after generation 2's files
        if self.name == ".metrics.jsonl.tmp":
            writes.append(self)
            if len(writes) == 3:
                self.touch()  # a part was written before the disk filled
                raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, text, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full_disk)
    said = r"metrics.jsonl: cannot write \(No space left on device\): stopped at gen.*the last complete checkpoint is"
    with pytest.raises(MtranError, match=said):
        runner.evolve("two_module", tmp_path / "r", cfg, backend="cpu", outputs=False)
    monkeypatch.undo()
    assert len((tmp_path / "r" / "metrics.jsonl").read_text().splitlines()) == 2  # whole, not half-written
    assert not list((tmp_path / "r").glob(".*.tmp")) and not (tmp_path / "r" / runfolder.LOCK).exists()
    resumed = runner.evolve(resume=tmp_path / "r", outputs=False)
    strip = lambda h: [[{k: v for k, v in g.items() if k != "seconds"} for g in run] for run in h]  # noqa: E731
    assert strip(resumed.history) == strip(full.history)


@pytest.fixture
def small_disk(tmp_path):
    """A 200 KiB filesystem of its own (tmpfs; root can mount one): a run fills it within a few
    generations. Skipped, with the reason, where this machine cannot mount one."""
    import subprocess

    mnt = tmp_path / "small"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small filesystem here ({r.stderr.strip() or 'mount failed'}): run as root")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_a_full_disk_says_which_checkpoint_a_resume_uses_and_the_resume_continues_exactly(tmp_path, small_disk):
    """On a real full filesystem (orbax's own writes fail in its thread, or metrics.jsonl's): one line
    naming the file, where the run stopped and the last complete checkpoint, which exists and resumes."""
    import subprocess

    cfg = settings.override(
        settings.defaults(),
        {"episode.seconds": 0.15, "ga.population": 4, "ga.generations": 40, "ga.stop_tolerance": 0.0},
    )
    full = runner.evolve("two_module", tmp_path / "full", cfg, backend="cpu", outputs=False)
    out = small_disk / "r"
    with pytest.raises(MtranError) as e:
        runner.evolve("two_module", out, cfg, backend="cpu", outputs=False)
    said = re.fullmatch(
        r"(\S+): cannot write( a checkpoint)? \(No space left on device\): stopped at generation (\d+); the last "
        r"complete checkpoint is generation (\d+): free space, then resume with mtran evolve --resume (\S+)",
        str(e.value),
    )
    assert said, str(e.value)
    assert said[1] in (str(out / "metrics.jsonl"), str(out / "checkpoints")) and said[5] == str(out)
    last = int(said[4])
    assert 0 < last < int(said[3]) < 40 and (out / "checkpoints" / str(last)).is_dir()
    subprocess.run(["mount", "-o", "remount,size=20m", str(small_disk)], check=True)
    resumed = runner.evolve(resume=out, outputs=False)
    strip = lambda h: [[{k: v for k, v in g.items() if k != "seconds"} for g in run] for run in h]  # noqa: E731
    assert strip(resumed.history) == strip(full.history)


def test_a_full_disk_while_the_report_is_written_is_one_line_naming_the_file(tmp_path, monkeypatch):
    import errno

    from mtran_jax.model import gait as analysis

    def full(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(analysis, "plot_fitness", full)
    cfg = settings.override(settings.defaults(), TINY)
    out = tmp_path / "r"
    said = f"{out / 'fitness.png'}: cannot write the report (No space left on "
    with pytest.raises(MtranError, match=re.escape(said)):
        runner.evolve("two_module", out, cfg, backend="cpu", video=False)
    assert (out / "checkpoints" / "1").is_dir() and not (out / runfolder.LOCK).exists()
