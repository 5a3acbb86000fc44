"""Orbax checkpoints of a run: the state pytree and a JSON item (history, generation) at
every generation, asynchronous; restore falls back past a damaged latest checkpoint (and, resuming, sets
it aside so that the run writes that step afresh)."""

from __future__ import annotations

import contextlib
import gc
import io
import logging
import shutil
import sys
from pathlib import Path
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from ..errors import MtranError, WriteError

# orbax's failures reach the caller as exceptions, each reported in one line; its own ERROR logs (a
# damaged metadata file, a failed write in its saving thread) would repeat them with tracebacks
logging.getLogger("absl").setLevel(logging.CRITICAL)
# a damaged checkpoint's failed reads end as asyncio tasks whose errors asyncio logs when they are
# collected, later than any redirect around the restore; the restore reports them in one line instead
logging.getLogger("asyncio").setLevel(logging.CRITICAL)


def _quiet_closed_loop(hook):
    """An unraisable-exception hook that drops the late callbacks of a damaged checkpoint's failed reads
    (tensorstore calling into orbax's event loop after the restore closed it: 'Event loop is closed',
    a traceback each, even after the one-line error) and passes everything else to ``hook``."""

    def quiet(u):
        if not (isinstance(u.exc_value, RuntimeError) and str(u.exc_value) == "Event loop is closed"):
            hook(u)

    return quiet


sys.unraisablehook = _quiet_closed_loop(sys.unraisablehook)


class Checkpoints:
    def __init__(self, directory: str | Path, every: int = 1, keep: int = 3):
        self.dir, self.damaged = Path(directory).absolute(), []
        if self.dir.exists() and not self.dir.is_dir():
            raise MtranError(f"{self.dir}: a file, not a folder of checkpoints")
        opts = ocp.CheckpointManagerOptions(
            max_to_keep=keep, save_interval_steps=every, enable_async_checkpointing=True, create=True
        )
        with contextlib.redirect_stderr(io.StringIO()):
            self.mngr = ocp.CheckpointManager(self.dir, options=opts, item_names=("state", "meta"))

    def save(self, step: int, state: Any, meta: dict, force: bool = False) -> None:
        """Starts writing checkpoint ``step`` (orbax finishes it in the background; a write that failed
        surfaces here, at the next save, or at ``wait``/``close``: a WriteError)."""
        state = jax.tree.map(np.asarray, state)
        with self._writing(step):
            self.mngr.save(
                step,
                args=ocp.args.Composite(state=ocp.args.StandardSave(state), meta=ocp.args.JsonSave(meta)),
                force=force,
            )

    @contextlib.contextmanager
    def _writing(self, step: int | None = None):
        """orbax's and tensorstore's failures to write (OSError, RESOURCE_EXHAUSTED, from its thread) as one
        WriteError naming the folder; anything else as it is."""
        try:
            yield
        except Exception as e:
            text = str(e)
            if not (isinstance(e, OSError) or "RESOURCE_EXHAUSTED" in text or "No space left" in text):
                raise
            why = e.strerror if isinstance(e, OSError) and e.strerror else "No space left on device"
            if "Read-only" in text or (isinstance(e, OSError) and e.errno == 30):
                why = "Read-only file system"
            raise WriteError(f"{self.dir}: cannot write a checkpoint ({why})") from None

    def steps(self) -> list[int]:
        return sorted(self.mngr.all_steps())

    @staticmethod
    def committed_in(folder: Path) -> list[int]:
        """The steps whose checkpoints are complete in ``folder`` (orbax renames a finished one, written as
        ``N.orbax-checkpoint-tmp``, to its number)."""
        try:
            return sorted(int(p.name) for p in Path(folder).iterdir() if p.name.isdigit() and p.is_dir())
        except OSError:
            return []

    def restore(self, like: Any) -> tuple[int, Any, dict, list[str]]:
        """(step, state, meta, warnings) of the newest checkpoint that reads back whole; the damaged
        steps skipped on the way stay in ``self.damaged`` for ``set_aside``."""
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, jax.tree.map(np.asarray, like))
        warnings, why, self.damaged = [], [], []
        for step in reversed(self.steps()):
            try:
                with contextlib.redirect_stderr(io.StringIO()):  # a damaged file: its reader threads print tracebacks
                    r = self.mngr.restore(
                        step,
                        args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore()),
                    )
                if r.meta is None or "history" not in r.meta:
                    raise ValueError("no run metadata")
                return step, jax.tree.map(np.asarray, r.state), r.meta, warnings
            except Exception as e:  # a damaged checkpoint: report it and use the one before
                with contextlib.redirect_stderr(io.StringIO()):
                    gc.collect()  # its failed reader tasks, collected (and printed) here, not later
                self.damaged.append(step)
                why.append(f"{step} ({type(e).__name__})")
                warnings.append(f"checkpoint {why[-1]} in {self.dir} is damaged; using an earlier one")
        raise MtranError(f"{self.dir}: no readable checkpoint" + (f": {', '.join(why)} damaged" if why else ""))

    def set_aside(self) -> str | None:
        """A resume moves the damaged checkpoints that ``restore`` skipped to ``damaged_checkpoints/``
        beside the folder: left in place, orbax would keep them (it does not save a step that exists),
        and every later resume would fall back to the same old step. The line to log, or None."""
        steps, aside = self.damaged, self.dir.parent / "damaged_checkpoints"
        if not steps:
            return None
        if jax.process_count() > 1:  # every process reads the shared folder: none may move it under the others
            return f"damaged checkpoints {', '.join(map(str, steps))} stay in {self.dir}"
        for step in steps:
            dest, k = aside / str(step), 1
            while dest.exists():  # set aside before: keep both
                dest, k = aside / f"{step}.{k}", k + 1
            try:
                aside.mkdir(exist_ok=True)
                shutil.move(self.dir / str(step), dest)
            except OSError as e:
                raise MtranError(
                    f"{self.dir / str(step)}: damaged, and cannot be set aside ({e.strerror or e})"
                ) from None
        self.mngr.reload()
        return f"damaged checkpoints {', '.join(map(str, steps))} moved to {aside}; the run writes them afresh"

    def wait(self) -> None:
        with self._writing():
            self.mngr.wait_until_finished()

    def close(self) -> None:
        try:
            with self._writing(), contextlib.redirect_stderr(io.StringIO()):  # its thread's own traceback
                self.mngr.wait_until_finished()
        finally:
            with contextlib.suppress(Exception), contextlib.redirect_stderr(io.StringIO()):
                self.mngr.close()
