"""``mtran info``: what a user needs to know of this machine before a long run: JAX and its devices,
which backends would run and which ``--backend auto`` picks and why, Warp's version and kernel cache,
JAX's compilation cache, the host's cores and memory."""

from __future__ import annotations

import os
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from .. import _env, backends
from ..sim import memory


def _version(dist: str) -> str | None:
    try:
        return version(dist)
    except PackageNotFoundError:
        return None


def _size(folder: Path) -> str:
    if not folder.is_dir():
        return "empty (not made yet)"
    files = [p for p in folder.rglob("*") if p.is_file()]
    return f"{len(files)} files, {sum(p.stat().st_size for p in files) / 2**20:.1f} MiB"


def cache_folder() -> Path:
    """JAX's compilation cache folder as ``_env.compilation_cache`` sets it (without turning it on)."""
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(os.environ.get("JAX_COMPILATION_CACHE_DIR") or os.path.join(home, "mtran_jax", "jax"))


def warp_cache() -> Path:
    """Where Warp keeps its compiled kernels (WARP_CACHE_PATH, else its default under the user's cache)."""
    if os.environ.get("WARP_CACHE_PATH"):
        return Path(os.environ["WARP_CACHE_PATH"])
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(home) / "warp" / (_version("warp-lang") or "")


def why_auto(gpu: bool, warp: bool, deterministic: bool) -> str:
    """The backend ``auto`` picks and the reason, in words (the rule of ``backends.pick``)."""
    pick = backends.pick("auto", deterministic, gpu)
    if not gpu:
        return f"{pick}: JAX sees no GPU, and MuJoCo C on every core is the fastest CPU backend"
    if deterministic:
        return f"{pick}: --deterministic on a GPU (XLA's deterministic ops; warp is not bitwise repeatable)"
    if not warp:
        return f'{pick}: a GPU without warp-lang (pip install -e ".[gpu]" brings it; warp is faster)'
    return f"{pick}: a GPU with warp-lang (MuJoCo Warp's kernels, the fastest)"


def lines() -> list[str]:
    """The report, one fact a line."""
    import jax

    devices = jax.devices()
    gpu = jax.default_backend() == "gpu"
    warp = backends.warp_available()
    mem = memory.physical_bytes()
    cuda = [d for d in ("jax-cuda13-plugin", "jax-cuda12-plugin") if _version(d)]
    out = [
        f"mtran_jax {_version('mtran_jax') or '(not installed)'}, Python {sys.version.split()[0]}",
        f"JAX {jax.__version__} (jaxlib {_version('jaxlib')}; CUDA plugin: "
        f"{', '.join(f'{d} {_version(d)}' for d in cuda) or 'none'}), default backend {jax.default_backend()}",
        "devices: " + ", ".join(f"{d.platform}:{d.id} {d.device_kind}" for d in devices),
        f"MuJoCo {_version('mujoco')}, MJX {_version('mujoco-mjx')}, "
        f"warp-lang {_version('warp-lang') or 'not installed'}",
        "backends that run here: "
        + ", ".join(
            ["cpu (MuJoCo C, every core)", f"mjx ({'GPU' if gpu else 'CPU: slow, for tests'})"]
            + ([f"warp ({'GPU' if gpu else 'CPU: slow, for tests'})"] if warp else [])
        ),
        f"--backend auto picks {why_auto(gpu, warp, False)}",
        f"--backend auto --deterministic picks {why_auto(gpu, warp, True)}",
        f"XLA deterministic GPU ops: {'on' if _env.deterministic() else 'off'} "
        f"(XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r})",
        f"JAX compilation cache: {cache_folder()} ({_size(cache_folder())}; MTRAN_CACHE=0 turns it off)",
        f"Warp kernel cache: {warp_cache()} ({_size(warp_cache())})" if warp else "Warp kernel cache: no warp-lang",
        f"host: {os.cpu_count()} cores, {mem / 2**30:.1f} GiB memory" if mem else f"host: {os.cpu_count()} cores",
    ]
    return out
