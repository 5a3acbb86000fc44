"""Scale-out: runs in one batch, islands, the population sharded over (forced) CPU devices."""

import json
import os
import socket
import subprocess
import sys

import pytest

from mtran_jax import evolve, settings

pytestmark = pytest.mark.slow  # end to end: pytest -m "not slow" leaves these out

SHARDED = """
import json, sys
import jax
jitted, jit = [], jax.jit  # every jitted function the run makes, to count the generation step's programs
jax.jit = lambda f, **kw: jitted.append((getattr(f, "__name__", ""), jit(f, **kw))) or jitted[-1][1]
from mtran_jax import evolve, settings
assert jax.device_count() == 4, jax.devices()
cfg = settings.override(settings.defaults(), {"episode.seconds": 0.45, "ga.population": 8, "ga.generations": 2,
                        "ga.stop_tolerance": 0.0})
four = evolve("two_module", sys.argv[1], cfg, backend="mjx", outputs=False)
print(json.dumps({"four": four.history, "step_programs": [j._cache_size() for n, j in jitted if n == "step"]}))
"""


def forced_cpu_devices(n: int) -> dict:
    # what mtran_jax set for this jaxlib, plus n devices; optimised, as a user's processes compile (under
    # the suite's unoptimised setting, conftest.py, 2 processes x 2 devices and 1 x 4 differ in the last bits)
    flags = os.environ.get("XLA_FLAGS", "").replace("--xla_backend_optimization_level=0", "").strip()
    env = dict(os.environ, XLA_FLAGS=f"{flags} --xla_force_host_platform_device_count={n}".strip())
    env.pop("JAX_PLATFORMS", None)
    return env


def _said(stderr: str) -> str:
    """What a failed process said: its lines naming an error or a timeout (JAX's own come before its stack)."""
    lines = [x for x in stderr.splitlines() if any(w in x for w in ("rror", "imeout", "DEADLINE", "Unavailable"))]
    return "\n".join(lines[:12])[:3000] or stderr[-800:]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def test_sharded_evolution_matches_one_device_and_restores_onto_one(tmp_path):
    """One evolution on 4 devices of one process, on 2 processes of 2 devices (jax.distributed) and on
    one device; the two processes also stop together on a SIGTERM sent to process 1 alone (JAX's
    preemption sync point: both checkpoint at one generation boundary and exit 130)."""
    import signal
    import time

    from mtran_jax.run import runs

    out = tmp_path / "sharded"
    two_hosts = tmp_path / "two_processes"
    # process 0 from the options, process 1 from the environment variables
    port = free_port()
    cmd = [sys.executable, "-m", "mtran_jax.cli", "evolve", "two_module", "--backend", "mjx", "--population", "8"]
    cmd += ["--generations", "500", "--seconds", "0.45", "--set", "ga.stop_tolerance=0", "--out", str(two_hosts)]
    cmd += ["--quiet"]
    procs = [
        subprocess.Popen(
            [*cmd, "--coordinator", f"localhost:{port}", "--num-processes", "2", "--process-id", "0"],
            env=forced_cpu_devices(2),
            stderr=subprocess.PIPE,
            text=True,
        ),
        subprocess.Popen(
            cmd,
            env=forced_cpu_devices(2)
            | {"JAX_COORDINATOR_ADDRESS": f"localhost:{port}", "JAX_NUM_PROCESSES": "2", "JAX_PROCESS_ID": "1"},
            stderr=subprocess.PIPE,
            text=True,
        ),
    ]
    p = subprocess.Popen(
        [sys.executable, "-c", SHARDED, str(out)],
        env=forced_cpu_devices(4),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    metrics, t0 = two_hosts / "metrics.jsonl", time.time()
    while (not metrics.exists() or len(metrics.read_text().splitlines()) < 2) and time.time() - t0 < 900:
        if any(q.poll() is not None for q in procs):  # one ended early: its error, not a wait of 15 minutes
            raise AssertionError([_said(q.communicate()[1]) for q in procs])
        time.sleep(0.2)
    procs[1].send_signal(signal.SIGTERM)
    errs = [q.communicate(timeout=900)[1] for q in procs]
    assert [q.returncode for q in procs] == [130, 130], [e[-800:] for e in errs]
    assert f"resume with mtran evolve --resume {two_hosts}" in errs[0].strip().splitlines()[-1]
    done = runs.load(two_hosts).generation  # the checkpoint both wrote, where metrics.jsonl ends
    assert done == len(metrics.read_text().splitlines()) >= 2
    # one device, in this process, while the four-device one runs: the reference, and the program the resumes reuse
    cfg = settings.override(settings.defaults(), {"episode.seconds": 0.45, "ga.population": 8, "ga.generations": 2,
                            "ga.stop_tolerance": 0.0})  # fmt: skip
    one = evolve("two_module", None, cfg, backend="mjx", outputs=False).history
    stdout, stderr = p.communicate(timeout=900)
    assert p.returncode == 0, stderr[-2000:]
    h = json.loads(stdout.strip().splitlines()[-1])
    hosts = [json.loads(line) for line in metrics.read_text().splitlines()][:2]
    strip = lambda rows: [{k: v for k, v in x.items() if k != "seconds"} for x in rows]  # noqa: E731
    assert strip(hosts) == strip(h["four"][0])  # same 4 devices, same per-device batch: identical
    assert h["step_programs"] == [1]  # the state is placed alike before and after a generation: one compile
    for a, b in zip(h["four"][0], one[0], strict=True):  # XLA may reorder float sums: 1e-4 relative
        for k in ("best", "mean", "length", "loss"):
            assert abs(a[k] - b[k]) <= 1e-4 * max(1.0, abs(b[k])), (k, a[k], b[k])
    # this process has one device: the checkpoint written with four restores here and goes on
    r = evolve(resume=out, generations=3, outputs=False)
    assert [x["generation"] for x in r.history[0]] == [1, 2, 3]
    assert strip(r.history[0][:2]) == strip(h["four"][0])
    # and the checkpoint the two processes wrote together restores in this one process
    r2 = evolve(resume=two_hosts, generations=done + 1, outputs=False)
    assert strip(r2.history[0][:2]) == strip(hosts) and len(r2.history[0]) == done + 1


def test_islands_migrate_the_best_around_the_ring(tmp_path):
    cfg = settings.override(
        settings.defaults(),
        {
            "episode.seconds": 0.45,
            "ga.population": 8,
            "ga.generations": 3,
            "island.interval": 2,
            "ga.stop_tolerance": 0,
        },
    )
    r = evolve("two_module", None, cfg, seeds=[0, 1, 2], backend="cpu", outputs=False)
    alone = evolve(
        "two_module",
        None,
        settings.override(cfg, {"island.interval": 0}),
        seeds=[0, 1, 2],
        backend="cpu",
        outputs=False,
    )
    strip = lambda rows: [{k: v for k, v in x.items() if k != "seconds"} for x in rows]  # noqa: E731
    for k in range(3):  # before the first migration the islands evolve exactly as lone runs
        assert strip(r.history[k][:2]) == strip(alone.history[k][:2])
    # migrated at generation 2: island k now holds island k-1's best, which it keeps (elitism)
    for k in range(3):
        assert r.history[k][2]["best"] >= max(r.history[(k - 1) % 3][1]["best"], r.history[k][1]["best"]) - 1e-6
