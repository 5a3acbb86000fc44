"""SIGINT and SIGTERM around a run, without interrupting native code: light enough to install before
JAX loads (it imports nothing of the package)."""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable

STOPS = (signal.SIGINT, signal.SIGTERM)


class Signals:
    """SIGINT and SIGTERM: the first only sets a flag (nothing is interrupted inside JAX, XLA or MuJoCo),
    which stops the loop at the next generation boundary (checkpointed) or, during start-up, at the next
    safe point (``check``); a second one stops at once: ``on_abort`` runs (locks released, the line that
    says how to go on), then the process ends with status 130 (the last complete checkpoint stays).

    A thread reads the signals from Python's wake-up file descriptor, which the C handler writes the
    moment a signal arrives, so the first is acknowledged (``say``) and the second honoured within a
    fraction of a second even while the main thread is inside a long compilation or simulation.
    ``hard=False`` (a run started from Python: the process is the caller's) makes a second SIGINT a
    KeyboardInterrupt in the main thread instead, at its next Python instruction.
    Installed by its maker (in the main thread; elsewhere it does nothing), restored by ``restore``."""

    def __init__(self, say: Callable[[str], None] | None = None, hard: bool = True):
        self.got, self.old, self.on_abort, self.say, self.hard = None, {}, [], say, hard
        self._fds, self._old_fd, self._seen, self._handled = None, None, 0, 0
        self._lock, self._said = threading.Lock(), False
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in STOPS:
            self.old[sig] = signal.signal(sig, self._handle)
        r, w = os.pipe()
        os.set_blocking(w, False)
        self._fds, self._old_fd = (r, w), signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        threading.Thread(target=self._watch, args=(r,), daemon=True, name="mtran-signals").start()

    def _handle(self, sig, frame):  # Python's handler, run by the main thread: the watcher acknowledges
        self._handled += 1
        if not self.hard and self._handled > 1 and sig == signal.SIGINT:
            raise KeyboardInterrupt
        self.got = self.got or sig

    def _watch(self, r: int) -> None:
        while chunk := _read(r):
            for sig in chunk:
                if sig not in STOPS:
                    continue
                self._seen += 1
                self.got = self.got or sig
                if self._seen == 1:
                    self._acknowledge()
                elif self.hard:
                    self._abort()
        os.close(r)

    def _acknowledge(self) -> None:
        """Says the first signal once: from the watcher the moment it arrives, or from the main thread
        where the loop reads the flag first (so the line always comes before the run's last lines)."""
        with self._lock:
            if self.got is not None and not self._said and self.say:
                self._said = True
                self.say(f"{signal.Signals(self.got).name}: stopping at the next generation boundary, with a "
                         "checkpoint (during start-up: at once); again: stop at once")  # fmt: skip

    def _abort(self) -> None:
        for f in list(self.on_abort):  # a copy: the main thread may be taking its callbacks off meanwhile
            try:
                f()
            except Exception:  # the process ends now whatever a clean-up does
                pass
        sys.stderr.flush()
        os._exit(130)

    def check(self) -> None:
        """At a safe point of the start-up: a signal received so far stops the run here."""
        if self.got is not None:
            raise KeyboardInterrupt

    def before(self, loop):
        """At a generation boundary: stop on a signal this or (several processes) any process got."""
        from . import distributed  # loaded with JAX by then (this module loads before JAX)

        self._acknowledge()
        got = distributed.agreed_signal(self.got, loop.generation)
        return None if got is None else f"signal {got}"

    def restore(self) -> None:
        for sig, h in self.old.items():
            signal.signal(sig, h)
        self.old = {}
        if self._fds is not None:
            signal.set_wakeup_fd(self._old_fd)
            os.close(self._fds[1])  # the watcher reads the end of its pipe and returns
            self._fds = None

    def after(self, loop, metrics) -> None:
        pass

    def stopping(self, loop) -> None:
        pass


class Interrupts:
    """SIGINT and SIGTERM as a KeyboardInterrupt (a command that needs no checkpoint), until ``restore``."""

    def __init__(self):
        self.old = {}
        if threading.current_thread() is threading.main_thread():
            for sig in STOPS:
                self.old[sig] = signal.signal(sig, _interrupt)

    def restore(self) -> None:
        for sig, h in self.old.items():
            signal.signal(sig, h)
        self.old = {}


def stderr_line(text: str) -> None:
    """``text`` as one line on file descriptor 2 in one write: the watcher thread's lines must not go
    through ``sys.stderr``, which the main thread may have redirected meanwhile (a checkpoint's writer
    is silenced that way)."""
    os.write(2, f"{text}\n".encode())


def _interrupt(sig, frame):
    raise KeyboardInterrupt


def _read(r: int) -> bytes:
    try:
        return os.read(r, 64)
    except OSError:
        return b""
