"""Process defaults that must be set before jax or mujoco are imported.

- XLA's CPU fusion emitters make MJX about 100x slower on the CPU; we turn them off
  when the user has not set XLA_FLAGS (the flag only affects the CPU backend;
  jaxlib >= 0.11 no longer knows it).
- Headless rendering through EGL where libEGL exists, unless MUJOCO_GL is set.
"""

import os

CPU_XLA_FLAGS = "--xla_cpu_use_fusion_emitters=false"


def _jaxlib_before(major: int, minor: int) -> bool:
    from importlib.metadata import PackageNotFoundError, version

    try:
        parts = version("jaxlib").split(".")
        return (int(parts[0]), int(parts[1])) < (major, minor)
    except (PackageNotFoundError, ValueError, IndexError):
        return False


# jaxlib 0.11 removed the flag (an unknown XLA flag is fatal), so only older ones get it
if "XLA_FLAGS" not in os.environ and _jaxlib_before(0, 11):
    os.environ["XLA_FLAGS"] = CPU_XLA_FLAGS
if "MUJOCO_GL" not in os.environ:
    import ctypes.util

    if ctypes.util.find_library("EGL"):  # mujoco fails to import with MUJOCO_GL=egl and no libEGL
        os.environ["MUJOCO_GL"] = "egl"
