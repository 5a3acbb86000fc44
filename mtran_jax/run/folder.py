"""A run folder: what a run owns in it, how ``--force`` clears it, and the lock that lets one process
own it at a time. A folder is a run's when its config.json is one a run wrote; ``--force`` removes
only the files and folders a run writes, never a user's own. Its metrics.jsonl is read back here too."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import socket
from pathlib import Path

from ..errors import MtranError, WriteError
from ..jsonfile import decode_json, read_bytes, read_json

RUN_FILES = ("config.json", "metrics.jsonl", "best.json", "fitness.png", "gait.png", "playback.csv")
RUN_FILES += ("best_gait.mp4", "best_gait.gif")
RUN_DIRS = ("checkpoints", "damaged_checkpoints", "tensorboard")  # tensorboard: --log tensorboard
LOCK = ".mtran.lock"
_CONFIG_KEYS = {"configuration", "settings", "seeds", "backend", "optimizer"}


class _Unreadable(MtranError):
    pass


class _Damaged(MtranError):
    pass


HISTORY_KEYS = ("generation", "best", "mean", "speed", "frequency")  # what every metrics.jsonl row holds
UNDEFINED_KEYS = ("length", "width", "loss", "frequency", "speed")  # NaN where no individual was valid


def read_history(f: Path) -> list[dict]:
    """The rows of a metrics.jsonl (a JSON object per generation); a damaged file is one line naming it."""
    try:
        text = Path(f).read_bytes().decode("utf-8")
    except OSError as e:
        raise MtranError(f"{f}: cannot read ({e.strerror})") from None
    except UnicodeDecodeError as e:
        raise MtranError(f"{f}: not UTF-8 text (byte {e.start})") from None
    rows = []
    for k, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except (ValueError, RecursionError):
            raise MtranError(f"{f}: line {k} is not JSON") from None
        if isinstance(row, dict):  # null: a term no valid individual had (``jsonfile.json_text``)
            row = {key: float("nan") if v is None and key in UNDEFINED_KEYS else v for key, v in row.items()}
        number = lambda v: isinstance(v, int | float) and not isinstance(v, bool)  # noqa: E731
        missing = [key for key in HISTORY_KEYS if not (isinstance(row, dict) and number(row.get(key)))]
        if missing:
            raise MtranError(f"{f}: line {k} is not a generation's row (no number for {', '.join(missing)})")
        rows.append(row)
    return rows


def write(path: Path, text: str) -> None:
    """A run file written whole or not at all (a temporary beside it, then renamed); a full disk or a
    read-only folder is a WriteError naming the file (the run adds where it stopped)."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise WriteError(f"{path}: cannot write ({e.strerror or e})") from None


def best_file(path: str | Path, said: str = "") -> str:
    """``path``, or for a run folder its best.json. A batch of seeds keeps one per seed: a batch's
    folder or its missing best.json is an MtranError naming the best of them (``said``: the option)."""
    p = Path(path)
    if p.is_dir():
        folder = p
    elif p.name == "best.json" and not p.exists():
        folder = p.parent
    else:
        return str(path)
    if (folder / "best.json").is_file():
        return str(folder / "best.json")
    if seeds := sorted(folder.glob("seed_*/best.json")):
        fit = {f: _fitness(read_json(f)) for f in seeds}
        best = max(fit, key=fit.get)
        raise MtranError(
            f"{said}{path}: {folder} is a batch of {len(seeds)} seeds, one best.json each: give one, "
            f"e.g. the best, {best} (fitness {fit[best]:.4g})"
        )
    return str(path)


def _fitness(doc) -> float:
    return doc.get("fitness", float("-inf")) if isinstance(doc, dict) else float("-inf")


def not_a_run(out: Path, keys: set[str] = _CONFIG_KEYS) -> str | None:
    """Why ``out`` holds no run's config.json (None: it holds one, with the ``keys`` a run writes)."""
    if out.exists() and not out.is_dir():
        return "a file, not a run folder"
    if not (out / "config.json").exists():
        if out.name.startswith("seed_") and is_run(out.parent):  # a seed of a --seeds batch
            return f"one seed of the batch {out.parent}, which holds the run (give that folder)"
        return "not a run folder (no config.json)"
    try:
        doc = decode_json(read_bytes(out / "config.json", _Unreadable), "config.json", _Damaged)
    except _Unreadable as e:
        return str(e).replace(str(out / "config.json"), "config.json")
    except _Damaged as e:
        return f"config.json is damaged ({str(e).removeprefix('config.json: ')})"
    missing = sorted(keys - set(doc)) if isinstance(doc, dict) else sorted(keys)
    return f"config.json is not one a run wrote (no {', '.join(missing)})" if missing else None


def is_run(out: Path) -> bool:
    """Whether ``out`` holds a run's config.json (the keys a run writes, as JSON)."""
    return not_a_run(out) is None


def _owned(out: Path) -> list[Path]:
    """The entries of ``out`` a run writes: its files, checkpoints, and seed_<S> folders of its files."""
    paths = [out / n for n in RUN_FILES + RUN_DIRS if (out / n).exists() or (out / n).is_symlink()]
    return paths + [d for d in out.glob("seed_*") if d.name[5:].lstrip("-").isdigit()]


def _foreign(out: Path) -> str | None:
    """What in a run's folder ``--force`` would have to delete that a run did not write (a link, a
    folder where a run writes a file, a user's file in a seed_<S> folder), named; None if nothing."""
    for p in _owned(out):
        if p.is_symlink():
            return f"{p} is a link (a run writes no links)"
        if p.name in RUN_FILES and not p.is_file():
            return f"{p} is not a file (a run writes a file there)"
        if p.name not in RUN_FILES and not p.is_dir():
            return f"{p} is not a folder (a run writes a folder there)"
        if p.name.startswith("seed_"):
            other = sorted(c.name for c in p.iterdir() if c.name not in RUN_FILES + RUN_DIRS or c.is_symlink())
            if other:
                return f"{p} holds files no run wrote ({', '.join(other[:3])})"
    return None


def _contents(out: Path) -> list[str]:
    """The names in ``out`` but what a start that stopped early leaves (its stale lock, an empty
    checkpoints folder)."""
    names = []
    for p in sorted(out.iterdir()):
        if p.name == LOCK or (p.name == "checkpoints" and p.is_dir() and not p.is_symlink() and not any(p.iterdir())):
            continue
        names.append(p.name + ("/" if p.is_dir() else ""))
    return names


def prepare(out: Path, force: bool) -> None:
    """Make ``out`` ready for a new run: a folder that holds anything but a run's own files (and what a
    start that stopped early leaves) is refused, with or without ``force``, naming what is in it; a
    run already there is refused unless ``force``, which first checks everything it would delete
    (links, a user's files) and then deletes all of it or nothing."""
    if out.exists() and not out.is_dir():
        raise MtranError(f"output folder {out}: a file, not a folder")
    if out.exists():
        if is_run(out):
            if not force:
                raise MtranError(
                    f"{out} already holds a run: use --resume {shlex.quote(str(out))} to continue it, or --force "
                    "to replace it"
                )
            if why := _foreign(out):
                raise MtranError(
                    f"--force {out}: {why}; nothing was removed: remove it yourself or choose another --out"
                )
            for p in _owned(out):
                shutil.rmtree(p) if p.is_dir() else p.unlink()
        elif (out / "config.json").exists():
            raise MtranError(
                f"{out}: its config.json is not a run's; --force removes only a run's own files: choose another --out"
            )
        elif names := _contents(out):
            shown = ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")
            raise MtranError(
                f"{out} is not empty and holds no run ({shown}): a run writes only into an empty folder or its own; "
                "choose another --out"
            )
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise MtranError(f"output folder {out}: not writable ({e.strerror})") from None


def claim(out: Path) -> Lock:
    """The lock of ``out``, made (with its parents) if it does not exist; before anything in it changes."""
    if out.exists() and not out.is_dir():
        raise MtranError(f"output folder {out}: a file, not a folder")
    try:
        made = not out.exists()
        out.mkdir(parents=True, exist_ok=True)
        lock = Lock(out)
        lock.made = made  # a start that fails before writing anything removes the folder it made
        return lock
    except OSError as e:
        raise MtranError(f"output folder {out}: not writable ({e.strerror})") from None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class Lock:
    """``out/.mtran.lock`` naming the process that owns the folder; a lock whose process (on this
    host) is gone is stale and taken over."""

    def __init__(self, out: Path):
        self.path = out / LOCK
        me = {"pid": os.getpid(), "host": socket.gethostname()}
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                holder = self._holder()
                if holder is None:  # perhaps being written this instant: never taken over unread
                    raise MtranError(
                        f"{self.path}: a damaged lock (no process id and host in it): if no run is using {out}, "
                        "remove it"
                    ) from None
                if holder["host"] != me["host"] or _alive(holder["pid"]):
                    raise MtranError(
                        f"{out} is in use by process {holder['pid']} on {holder['host']} "
                        f"(if that process is gone, remove {self.path})"
                    ) from None
                self.path.unlink(missing_ok=True)  # stale: its process is gone
                continue
            except OSError as e:
                raise MtranError(f"{self.path}: cannot make the lock ({e.strerror or e})") from None
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            self.held = True
            return
        raise MtranError(f"{out}: could not take the lock {self.path}")

    def _holder(self) -> dict | None:
        """The lock's {pid, host}; None where it holds no such pair (damaged, unreadable, not a file)."""
        try:
            doc = decode_json(read_bytes(self.path), str(self.path))
        except MtranError:
            return None
        ok = isinstance(doc, dict) and isinstance(doc.get("host"), str)
        pid = doc.get("pid") if ok else None
        return doc if isinstance(pid, int) and not isinstance(pid, bool) and 0 < pid < 2**31 else None

    def release(self) -> None:
        if getattr(self, "held", False):
            self.path.unlink(missing_ok=True)
            self.held = False
            if getattr(self, "made", False) and not any(self.path.parent.iterdir()):
                self.path.parent.rmdir()  # made by this start and still empty: leave nothing behind
