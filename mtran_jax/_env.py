"""Process defaults that must be set before jax or mujoco are imported.

- XLA's CPU fusion emitters make MJX far slower on the CPU (docs/design.md); we turn them off
  when the user has not set XLA_FLAGS (the flag only affects the CPU backend;
  jaxlib >= 0.11 no longer knows it).
- XLA's GPU scatter-adds are not bit-repeatable, and contact dynamics amplify the last-bit
  differences (docs/design.md says by how much): we add ``--xla_gpu_deterministic_ops=true`` (same
  seed, same result on the mjx backend; it costs speed, see docs/benchmarks) unless
  MTRAN_DETERMINISTIC=0. It changes nothing on the CPU and does not reach Warp's kernels. ``mtran``
  decides it per command before JAX starts (``set_deterministic``): on for ``--deterministic`` and the
  mjx backend, off for warp.
- Headless rendering through EGL where libEGL exists, unless MUJOCO_GL is set; a MUJOCO_GL the
  user set that names no renderer ends a script's top-level ``import mujoco`` in one line, exit 2.
- ``mtran evolve`` keeps JAX's compiled programs on disk (``compilation_cache``), so a second run of
  the same shapes loads them instead of compiling.
"""

import os
import sys

CPU_XLA_FLAGS = "--xla_cpu_use_fusion_emitters=false"
DETERMINISTIC_FLAG = "--xla_gpu_deterministic_ops=true"
OWN_FLAGS = {CPU_XLA_FLAGS.split("=")[0], DETERMINISTIC_FLAG.split("=")[0]}  # the XLA flags this module may add
PLATFORMS = ("cpu", "cuda", "gpu", "rocm", "tpu", "metal")  # JAX_PLATFORMS' names (and installed plugins')


def _jaxlib_before(major: int, minor: int) -> bool:
    from importlib.metadata import PackageNotFoundError, version

    try:
        parts = version("jaxlib").split(".")
        return (int(parts[0]), int(parts[1])) < (major, minor)
    except (PackageNotFoundError, ValueError, IndexError):
        return False


USER_XLA_FLAGS = os.environ.get("XLA_FLAGS")  # as the user set them, before this module adds any
# jaxlib 0.11 removed the flag (an unknown XLA flag is fatal), so only older ones get it
if "XLA_FLAGS" not in os.environ and _jaxlib_before(0, 11):
    os.environ["XLA_FLAGS"] = CPU_XLA_FLAGS
if os.environ.get("MTRAN_DETERMINISTIC", "1") != "0" and "xla_gpu_deterministic_ops" not in os.environ.get(
    "XLA_FLAGS", ""
):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {DETERMINISTIC_FLAG}".strip()
_USER_GL = "MUJOCO_GL" in os.environ
if not _USER_GL:
    import ctypes.util

    if ctypes.util.find_library("EGL"):  # mujoco fails to import with MUJOCO_GL=egl and no libEGL
        os.environ["MUJOCO_GL"] = "egl"

BAD_RENDERER = "invalid value for environment variable MUJOCO_GL"  # what `import mujoco` raises


def renderer_line() -> str:
    return f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}: not a renderer MuJoCo knows (egl, osmesa, glfw or disabled)"


def _one_line_renderer(hook):
    """A script imports mujoco at its top, before ``cli.script`` can catch what a MUJOCO_GL that names
    no renderer raises: that error alone ends in one line and exit 2 instead of a traceback."""

    def excepthook(kind, value, tb):
        if not (issubclass(kind, RuntimeError) and str(value).startswith(BAD_RENDERER)):
            return hook(kind, value, tb)
        sys.stderr.write(f"{os.path.basename(sys.argv[0]) or 'python'}: error: {renderer_line()}\n")
        sys.stderr.flush()
        os._exit(2)

    return excepthook


if _USER_GL:  # the EGL this module sets is one MuJoCo knows
    sys.excepthook = _one_line_renderer(sys.excepthook)


def deterministic() -> bool:
    """Whether XLA's deterministic GPU ops are in force (as XLA_FLAGS says)."""
    return "xla_gpu_deterministic_ops=true" in os.environ.get("XLA_FLAGS", "")


def set_deterministic(on: bool) -> None:
    """Turn XLA's deterministic GPU ops on or off; XLA reads its flags once, when JAX's first backend
    starts, so this must come before (a later call is refused)."""
    if on == deterministic():
        return
    from jax._src import xla_bridge

    if xla_bridge.backends_are_initialized():
        raise RuntimeError("set_deterministic: JAX's backends have started; XLA no longer reads its flags")
    flags = [f for f in os.environ.get("XLA_FLAGS", "").split() if "xla_gpu_deterministic_ops" not in f]
    os.environ["XLA_FLAGS"] = " ".join(flags + ([DETERMINISTIC_FLAG] if on else []))


def gpu_likely() -> bool:
    """Whether JAX will find a GPU, guessed without starting it (for flags that must precede it): a
    CUDA plugin installed, an NVIDIA driver loaded and JAX_PLATFORMS not limited to the CPU."""
    import importlib.util

    platforms = os.environ.get("JAX_PLATFORMS", "")
    if platforms and "cuda" not in platforms and "gpu" not in platforms:
        return False
    plugin = any(importlib.util.find_spec(n) for n in ("jax_cuda13_plugin", "jax_cuda12_plugin"))
    return plugin and os.path.exists("/proc/driver/nvidia/version")


def compilation_cache() -> str | None:
    """Turn on JAX's persistent compilation cache (for a cpu or mjx run; not warp, whose programs call
    Warp's kernels through FFI targets each process registers and numbers in the order it creates
    them, so a program loaded from disk is not known to find its own): in JAX_COMPILATION_CACHE_DIR
    where the user set it, else ``$XDG_CACHE_HOME/mtran_jax/jax`` (``~/.cache/mtran_jax/jax``);
    MTRAN_CACHE=0 leaves it off. Returns the folder."""
    if os.environ.get("MTRAN_CACHE", "1") == "0":
        return None
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = os.environ.get("JAX_COMPILATION_CACHE_DIR") or os.path.join(home, "mtran_jax", "jax")
    import jax

    jax.config.update("jax_compilation_cache_dir", folder)
    return folder


def environment_line() -> str | None:
    """One line where an environment variable the tool depends on would stop JAX or XLA whatever the
    backend: a JAX_PLATFORMS entry JAX knows no platform of (the cpu backend would pass it by), an
    XLA_FLAGS that XLA refuses (its fatal log at the first backend start: asked of a short-lived
    Python where the flags are not only this module's own). None where all is well."""
    plat = os.environ.get("JAX_PLATFORMS", "")
    known = set(PLATFORMS) | _plugins()
    for name in [p.strip() for p in plat.split(",") if p.strip()]:
        if name.lower() not in known:
            return (
                f"JAX could not start JAX_PLATFORMS={plat}: {name!r} is not a platform JAX knows "
                f"({', '.join(sorted(known))}) (unset JAX_PLATFORMS to let JAX choose)"
            )
    flags = os.environ.get("XLA_FLAGS", "").split()
    if all(f.split("=")[0] in OWN_FLAGS for f in flags):
        return None
    import subprocess

    env = {**os.environ, "JAX_PLATFORMS": "cpu"}  # XLA reads its flags as the CPU client starts
    code = "import jax; jax.devices()"
    try:
        r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired):
        return None  # no verdict: the run itself will tell
    if r.returncode == 0:
        return None
    said = [x for x in r.stderr.splitlines() if "XLA_FLAGS" in x or "flag" in x.lower()]
    why = said[-1].split("] ", 1)[-1].strip() if said else f"a Python with them exits {r.returncode}"
    return f"XLA_FLAGS={USER_XLA_FLAGS or os.environ['XLA_FLAGS']!r}: XLA refuses it ({why[:200]}); correct or unset it"


def _plugins() -> set[str]:
    """The platforms installed JAX plugins add (their entry points' names)."""
    from importlib.metadata import entry_points

    try:
        return {e.name.lower() for e in entry_points(group="jax_plugins")}
    except Exception:  # a broken distribution's metadata: only the built-in names
        return set()
