"""Process defaults that must be set before jax or mujoco are imported.

- XLA's CPU fusion emitters make MJX about 100x slower on the CPU; we turn them off
  when the user has not set XLA_FLAGS (the flag only affects the CPU backend;
  jaxlib >= 0.11 no longer knows it).
- XLA's GPU scatter-adds are not bit-repeatable, and contact dynamics amplify the last-bit
  differences (150 episodes of (a) evaluated twice on an H100 differed in 116 fitness values, by up
  to 0.54): we add ``--xla_gpu_deterministic_ops=true`` (same seed, same result; measured 0.54x the
  speed at population 150 and 0.43x at 1,500 on an H100, 0.55x at 4,096 on an H200) unless
  MTRAN_DETERMINISTIC=0. It changes nothing on the CPU.
- Headless rendering through EGL where libEGL exists, unless MUJOCO_GL is set.
"""

import os

CPU_XLA_FLAGS = "--xla_cpu_use_fusion_emitters=false"
DETERMINISTIC_FLAG = "--xla_gpu_deterministic_ops=true"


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
if os.environ.get("MTRAN_DETERMINISTIC", "1") != "0" and "xla_gpu_deterministic_ops" not in os.environ.get(
    "XLA_FLAGS", ""
):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {DETERMINISTIC_FLAG}".strip()
if "MUJOCO_GL" not in os.environ:
    import ctypes.util

    if ctypes.util.find_library("EGL"):  # mujoco fails to import with MUJOCO_GL=egl and no libEGL
        os.environ["MUJOCO_GL"] = "egl"
