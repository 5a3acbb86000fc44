"""Live curves of a run (``mtran evolve --log tensorboard``): a callback of the run loop that writes,
each generation, every run's best and mean fitness, speed, frequency and the best's fitness terms as
TensorBoard scalars, in ``tensorboard/`` beside the run's metrics.jsonl (each seed of a batch its own
folder, so TensorBoard shows the seeds as runs). metrics.jsonl stays the source of a run's history;
these files are for watching (``tensorboard --logdir OUT``). Through tensorboardX (the ``tensorboard``
extra), a small writer with no TensorFlow."""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import MtranError
from . import distributed
from .callbacks import Callback

LOGGERS = ("tensorboard",)
TAGS = {  # metrics.jsonl's key -> the scalar's tag
    "best": "fitness/best",
    "mean": "fitness/mean",
    "std": "fitness/std",
    "speed": "gait/speed",
    "frequency": "gait/frequency",
    "length": "terms/length",
    "width": "terms/width",
    "loss": "terms/loss",
    "valid": "population/valid",
}


def writer_class():
    """tensorboardX's SummaryWriter; its absence is one line saying how to install it."""
    try:
        from tensorboardX import SummaryWriter
    except ImportError:
        raise MtranError('--log tensorboard needs tensorboardX: pip install -e ".[tensorboard]"') from None
    return SummaryWriter


def folders(out: Path, seeds: list[int]) -> list[Path]:
    """Each run's event folder: beside its metrics.jsonl (``out/seed_<S>/`` in a batch of several)."""
    return [(out if len(seeds) == 1 else out / f"seed_{s}") / "tensorboard" for s in seeds]


class TensorBoard(Callback):
    """Scalars per generation, step = the generation. A resumed run starts its writers with
    ``purge_step`` at its first generation, so TensorBoard drops what a stopped run wrote past its
    last checkpoint (those generations run again)."""

    def __init__(self, out: Path, seeds: list[int], start: int):
        cls = writer_class()
        self.writers = []
        if distributed.is_primary():
            purge = start + 1 if start else None
            self.writers = [cls(str(f), purge_step=purge, flush_secs=10) for f in folders(out, seeds)]

    def after(self, loop, metrics):
        for r, w in enumerate(self.writers):
            row = loop.history[r][-1] if loop.history[r] else None
            if row is None or row["generation"] != loop.generation:  # a run the stop rule ended
                continue
            for key, tag in TAGS.items():
                v = row.get(key)
                if isinstance(v, int | float) and math.isfinite(v):
                    w.add_scalar(tag, float(v), row["generation"])
            w.flush()

    def stopping(self, loop):
        for w in self.writers:
            w.close()
        self.writers = []
