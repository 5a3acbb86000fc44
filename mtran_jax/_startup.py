"""The first moments of ``mtran`` (and of ``python -m mtran_jax`` / ``python -m mtran_jax.cli``): from
the package's first import until the command's own handler, a Ctrl-C or SIGTERM ends the process in
one line and status 130, not in a traceback from inside an import. Nothing exists yet to save or
clean up (no folder is made before the command's handler is in place), so it ends at once.

Installed only where the process was started as the tool: a program that imports mtran_jax keeps
its own signal handling. Imports nothing but the standard library's os, signal and sys."""

from __future__ import annotations

import os
import signal
import sys

MODULES = ("mtran_jax", "mtran_jax.cli")  # what `python -m` runs as the tool


def tool_words() -> list[str] | None:
    """The words after the tool's name where this process was started as the tool, else None."""
    if os.path.basename(sys.argv[0]) == "mtran":  # the console script (argv[0] is its path)
        return sys.argv[1:]
    argv = getattr(sys, "orig_argv", [])
    for i, word in enumerate(argv[:-1]):
        if word == "-m":
            return argv[i + 2 :] if argv[i + 1] in MODULES else None
    return None


def _line(words: list[str]) -> str:
    cmd = next((w for w in words if not w.startswith("-")), "")
    again = ": run the same command again" if cmd == "evolve" else ""
    return f"mtran{' ' + cmd if cmd else ''}: interrupted{again}\n"


def guard() -> None:
    """In a process started as the tool, SIGINT and SIGTERM end it in one line and status 130 until
    the command installs its own handlers (``cli.main``)."""
    words = tool_words()
    if words is None:
        return
    line = _line(words).encode()

    def stop(sig, frame):
        os.write(2, line)
        os._exit(130)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, stop)
