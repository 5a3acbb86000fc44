"""The run folder and the process around a run, as callbacks of ``loop.train``: checkpoints,
metrics.jsonl, the progress bar, warp's overflow warnings, generations with no valid individual, the
time limit (and the signals, ``signals.Signals``)."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import MtranError
from ..jsonfile import json_text
from . import distributed
from . import folder as runfolder
from .loop import Loop
from .signals import Signals  # noqa: F401  (a callback too: it stops the loop)


class Callback:
    """Does nothing; subclasses override what they need (see ``loop.Callback``)."""

    def before(self, loop: Loop) -> str | None:
        return None

    def after(self, loop: Loop, metrics: dict) -> None:
        pass

    def stopping(self, loop: Loop) -> None:
        pass


def write_metrics(out: Path, seeds: list[int], history: list[list[dict]]) -> None:
    """metrics.jsonl per run (``out/seed_<S>/`` in a batch of several seeds), each written whole."""
    for r, s in enumerate(seeds):
        folder = out if len(seeds) == 1 else out / f"seed_{s}"
        try:
            folder.mkdir(exist_ok=True)
        except OSError as e:
            raise MtranError(f"{folder}: cannot make the folder ({e.strerror})") from None
        text = "".join(json_text(h) + "\n" for h in history[r])
        runfolder.write(folder / "metrics.jsonl", text)


class MetricsFile(Callback):
    def __init__(self, out: Path, seeds: list[int]):
        self.out, self.seeds = out, seeds

    def after(self, loop, metrics):
        if distributed.is_primary():
            write_metrics(self.out, self.seeds, loop.history)


class Checkpointing(Callback):
    """An orbax checkpoint every ``every`` generations, carrying the run's identity; one more where the
    loop stops early between two, so a resume continues exactly there."""

    def __init__(self, ckpt, every: int, identity: str):
        self.ckpt, self.every, self.identity = ckpt, every, identity

    def _save(self, loop: Loop, force: bool = False) -> None:
        gen = loop.generation
        meta = {"generation": gen, "history": loop.history, "active": loop.active.tolist(), "stopped": loop.stopped}
        self.ckpt.save(gen, loop.state, meta | {"identity": self.identity}, force=force)

    def after(self, loop, metrics):
        self._save(loop)  # a full disk: a WriteError (``checkpoint.Checkpoints``)

    def stopping(self, loop):
        try:
            if loop.reason is not None and loop.generation and loop.generation % self.every:
                self._save(loop, force=True)
        finally:
            self.ckpt.close()


class Progress(Callback):
    """A bar redrawn in place on a terminal; one line per generation where stderr is a file or a pipe
    (a batch job's log)."""

    def __init__(self, total: int):
        self.total, self.t0, self.done0 = total, time.time(), None
        self.tty = sys.stderr.isatty()

    def after(self, loop, metrics):
        gen = loop.generation
        if self.done0 is None:  # the clock starts after the first generation (its time is compilation's)
            self.done0, self.t0 = gen, time.time()
        done = gen - self.done0
        eta = f"{(time.time() - self.t0) / done * (self.total - gen):5.0f}s" if done else "    ?s"
        best = max(h[-1]["best"] for h in loop.history if h)
        means = [h[-1]["mean"] for h in loop.history if h and h[-1]["valid"] > 0]  # a mean over valid ones
        mean = f"{float(np.mean(means)):9.2f}" if means else "     none"
        bar = "#" * int(20 * gen / self.total)
        line = f"[{bar:<20}] gen {gen}/{self.total}  best {best:9.2f}  mean {mean}  ETA {eta} "
        sys.stderr.write(f"\r{line}" if self.tty else f"{line.rstrip()}\n")
        sys.stderr.flush()

    def stopping(self, loop):
        if self.tty:
            sys.stderr.write("\n")


class Overflow(Callback):
    """warp: a generation in which individuals lost contacts or constraint rows, one line each."""

    def __init__(self, sizes, log):
        self.sizes, self.log = sizes, log

    def after(self, loop, metrics):
        n = int(metrics["overflow"])
        if n > 0:
            loop.warnings.append(overflow_line(n, loop.generation, self.sizes))
            self.log(f"warning: {loop.warnings[-1]}")


def overflow_line(n: int, gen: int, sizes) -> str:
    return (
        f"generation {gen}: warp dropped contacts or constraint rows in {n} individuals (their physics is wrong): "
        f"raise physics.contacts (now {sizes.contacts} per world) or physics.rows (now {sizes.rows} per world)"
    )


class NoneValid(Callback):
    """A run whose generation kept no individual valid, one line the first time for each run: its
    physics settings may be unphysical (a motor too strong for the time step, say)."""

    def __init__(self, seeds: list[int], log):
        self.seeds, self.log, self.said = seeds, log, set()

    def after(self, loop, metrics):
        for r, rows in enumerate(loop.history):
            if rows and rows[-1]["generation"] == loop.generation and rows[-1]["valid"] == 0 and r not in self.said:
                self.said.add(r)
                loop.warnings.append(
                    f"seed {self.seeds[r]}, generation {loop.generation}: no individual stayed valid (its simulation "
                    "went non-finite, or its COM rose above the height limit or its root passed the speed limit): "
                    "the physics settings may be unphysical"
                )
                self.log(f"warning: {loop.warnings[-1]}")


class TimeLimit(Callback):
    """Stops before a generation that would end past ``limit`` seconds from ``started`` (the last
    generation's time is the estimate); refuses a limit that leaves no generation at all."""

    def __init__(self, limit: float, started: float, start_generation: int):
        self.limit, self.started, self.start_generation = limit, started, start_generation

    @staticmethod
    def check(limit) -> None:
        """A limit that is no positive number of seconds, refused before the run starts."""
        number = isinstance(limit, int | float) and not isinstance(limit, bool)
        if limit is not None and not (number and math.isfinite(limit) and limit > 0):
            raise MtranError(f"time_limit {limit!r}: expected a positive number of seconds")

    def before(self, loop):
        now = time.time()
        if now - self.started + loop.last_seconds <= self.limit:
            return None
        gen = loop.generation
        if gen == self.start_generation:  # nothing done: resuming again would not get further
            raise MtranError(
                f"--time-limit {self.limit:g} s: reached before the first generation of this run "
                f"(start-up took {now - self.started:.0f} s): give it more time"
            )
        loop.stopped = [
            f"time limit at generation {gen}" if a else s for s, a in zip(loop.stopped, loop.active, strict=True)
        ]
        return "time limit"
