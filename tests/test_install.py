"""The package stands alone: built as a wheel and installed outside the checkout, ``mtran bench`` runs."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # end to end: pytest -m "not slow" leaves these out

ROOT = Path(__file__).parent.parent


def test_the_installed_wheel_runs_bench_outside_the_checkout(tmp_path):
    build = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path / "w"), str(ROOT)]
    try:
        import setuptools

        if int(setuptools.__version__.split(".")[0]) >= 68:
            build.insert(4, "--no-build-isolation")  # no download where the build backend is here already
    except ImportError:
        pass
    subprocess.run(build, check=True, capture_output=True, timeout=300)
    (wheel,) = (tmp_path / "w").glob("mtran_jax-*.whl")
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    env = os.environ | {"PYTHONPATH": str(site)}
    work = tmp_path / "elsewhere"
    work.mkdir()

    def mtran(*args):
        code = "import sys, mtran_jax, mtran_jax.cli as c; print(mtran_jax.__file__); sys.exit(c.main(sys.argv[1:]))"
        return subprocess.run(
            [sys.executable, "-c", code, *args], cwd=work, env=env, capture_output=True, text=True, timeout=600
        )

    p = mtran("bench", "--help")
    assert p.returncode == 0 and "--backends" in p.stdout, p.stderr[-800:]
    assert p.stdout.splitlines()[0].startswith(str(site))  # the installed copy, not the checkout
    out = work / "b.json"
    p = mtran(
        "bench",
        "--no-mjx",
        "--configs",
        "two_module",
        "--pops",
        "4",
        "--seconds",
        "0.15",
        "--repeats",
        "1",
        "--set",
        "physics.iterations=4",
        "--fidelity-seconds",
        "0.15",
        "--out",
        str(out),
    )
    assert p.returncode == 0, p.stderr[-800:]
    doc = json.loads(out.read_text())
    assert doc["rows"][0]["cpu"]["valid"] == 4
    assert doc["fidelity"]["keeps"] is True  # the shipped gaits were found and judged (a no-op lever keeps them)
