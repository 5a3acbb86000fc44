"""SIGINT and SIGTERM around a run, without interrupting native code: light enough to install before
JAX loads (it imports nothing of the package)."""

from __future__ import annotations

import signal
import threading


class Signals:
    """SIGINT and SIGTERM: the first only sets a flag (nothing is interrupted inside JAX, XLA or MuJoCo),
    which stops the loop at the next generation boundary (checkpointed) or, during start-up, at the next
    safe point (``check``); a second SIGINT stops at once (the last complete checkpoint stays). Installed
    by its maker, restored by ``restore``."""

    def __init__(self):
        self.got, self.old = None, {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.old[sig] = signal.signal(sig, self._handle)

    def _handle(self, sig, frame):
        if self.got is not None and sig == signal.SIGINT:
            raise KeyboardInterrupt
        self.got = sig

    def check(self) -> None:
        """At a safe point of the start-up: a signal received so far stops the run here."""
        if self.got is not None:
            raise KeyboardInterrupt

    def before(self, loop):
        """At a generation boundary: stop on a signal this or (several processes) any process got."""
        from . import distributed  # loaded with JAX by then (this module loads before JAX)

        got = distributed.agreed_signal(self.got, loop.generation)
        return None if got is None else f"signal {got}"

    def restore(self) -> None:
        for sig, h in self.old.items():
            signal.signal(sig, h)
        self.old = {}

    def after(self, loop, metrics) -> None:
        pass

    def stopping(self, loop) -> None:
        pass
