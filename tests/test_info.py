"""``mtran info`` and the GPU install path (checked without a GPU)."""

import tomllib
from importlib.metadata import requires, version
from pathlib import Path

import jax
import pytest
from packaging.requirements import Requirement

from mtran_jax import cli
from mtran_jax.cli import info


@pytest.mark.parametrize(
    "gpu, warp, deterministic, pick",
    [(False, True, False, "cpu"), (True, True, False, "warp"), (True, False, False, "mjx"), (True, True, True, "mjx")],
)
def test_auto_is_explained_by_the_rule_it_follows(gpu, warp, deterministic, pick, monkeypatch):
    monkeypatch.setattr(info.backends, "warp_available", lambda: warp)
    said = info.why_auto(gpu, warp, deterministic)
    assert said.split(":")[0] == pick == info.backends.pick("auto", deterministic, gpu)


def test_info_prints_devices_backends_caches_and_the_host(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "jax"))
    (tmp_path / "jax").mkdir()
    (tmp_path / "jax" / "a").write_bytes(b"x" * 2**20)
    assert cli.main(["info"]) == 0
    out = capsys.readouterr().out.splitlines()
    facts = {line.split(" ")[0]: line for line in reversed(out)}  # the first line of each word
    assert facts["JAX"].startswith(f"JAX {jax.__version__} (jaxlib ")
    assert facts["devices:"] == "devices: " + ", ".join(f"{d.platform}:{d.id} {d.device_kind}" for d in jax.devices())
    gpu = jax.default_backend() == "gpu"
    assert f"--backend auto picks {info.why_auto(gpu, info.backends.warp_available(), False)}" in out
    assert f"JAX compilation cache: {tmp_path / 'jax'} (1 files, 1.0 MiB; MTRAN_CACHE=0 turns it off)" in out
    assert facts["host:"].startswith(f"host: {__import__('os').cpu_count()} cores")


def test_the_gpu_extra_brings_jax_cuda_build_in_the_supported_range_and_warp():
    """``pip install -e ".[gpu]"``: jax[cuda13] over the same JAX range as the base dependency (the
    installed JAX declares that extra and pins its plugin to itself), and warp-lang."""
    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]
    base = {Requirement(r).name: Requirement(r) for r in project["dependencies"]}
    gpu = {Requirement(r).name: Requirement(r) for r in project["optional-dependencies"]["gpu"]}
    assert gpu["jax"].extras == {"cuda13"} and gpu["jax"].specifier == base["jax"].specifier
    assert gpu["warp-lang"].specifier == Requirement(project["optional-dependencies"]["warp"][0]).specifier
    assert version("jax") in base["jax"].specifier
    plugin = [Requirement(r) for r in requires("jax") if 'extra == "cuda13"' in r and "plugin" in r]
    assert plugin and version("jax") in plugin[0].specifier  # the CUDA plugin of this very JAX
