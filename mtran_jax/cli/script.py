"""What ends a command or a script: bad input (the user's or the machine's) as one line and a non-zero exit,
a fault with its traceback."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from .. import _env
from ..errors import MtranError
from .parser import file_error


def script(main) -> None:
    """Run a benchmark or experiment script's ``main()``: bad input (an MtranError) ends with one line on
    stderr naming it and exit 2, no traceback, as for ``mtran``."""
    prog = Path(sys.argv[0]).name
    try:
        if line := _env.environment_line():
            raise MtranError(line)
        main()
    except KeyboardInterrupt as e:  # Ctrl-C, or a run that a signal stopped (runner.finished says where)
        print(f"{prog}: interrupted{f': {e}' if str(e) else ''}", file=sys.stderr)
        raise SystemExit(130) from None
    except Exception as e:
        if (line := bad_input(e)) is None:
            raise
        print(f"{prog}: error: {line}", file=sys.stderr)
        raise SystemExit(2) from None


def bad_input(e: Exception) -> str | None:
    """The one line for what is the user's input or machine, not a fault of the tool: an MtranError, a
    file the user named (an OSError with its file name), a JAX backend or a MUJOCO_GL that cannot start.
    None for a fault (its traceback is kept)."""
    if isinstance(e, MtranError):
        return str(e)
    if isinstance(e, OSError):
        return None if e.filename is None else file_error(e)
    if isinstance(e, RuntimeError | AssertionError):
        return backend_failure(e)
    return None


def backend_failure(e: BaseException) -> str | None:
    """One line where ``e`` came from JAX failing to start its backends (JAX_PLATFORMS naming a device
    this machine lacks, a broken CUDA install: asked again, JAX fails again) or from MuJoCo refusing
    MUJOCO_GL. None for any other fault (its traceback is kept)."""
    if str(e).startswith(_env.BAD_RENDERER):
        return _env.renderer_line()
    if "jax" not in sys.modules:
        return None
    try:
        sys.modules["jax"].devices()
        return None
    except Exception as again:  # what JAX says, else what it raised first
        e = again if str(again).strip() else e
    plat = os.environ.get("JAX_PLATFORMS")
    why = str(e).strip().splitlines()[0] if str(e).strip() else f"no backend started ({type(e).__name__})"
    if plat:
        return f"JAX could not start JAX_PLATFORMS={plat}: {why} (unset JAX_PLATFORMS to let JAX choose)"
    return f"JAX could not start its backend: {why}"
