"""Reading a user's JSON file (bounded, strict, every fault one line naming the file) and the one JSON
writer (strict JSON: no NaN)."""

import json
import math
import os
import stat
from collections.abc import Mapping
from pathlib import Path

from .errors import MtranError


class _KeyTwice(ValueError):
    pass


MAX_BYTES = 16 * 2**20  # a configuration, settings or genome file is far smaller
MAX_DEPTH = 64  # nesting of JSON arrays and objects


def decode_json(text_or_bytes, source: str, error=None):
    """JSON from bytes or text: UTF-8 only (a leading byte-order mark allowed), at most ``MAX_BYTES``
    and ``MAX_DEPTH`` deep, no NaN or Infinity, no integer of thousands of digits, no key twice in one
    object; anything else is ``error`` (default MtranError) with one line naming ``source``."""
    error = error or MtranError
    data = text_or_bytes
    if len(data) > MAX_BYTES:
        raise error(f"{source}: larger than {MAX_BYTES // 2**20} MiB")
    if isinstance(data, bytes):
        try:
            data = data.decode("utf-8")
        except UnicodeDecodeError as e:
            raise error(f"{source}: not UTF-8 text (byte {e.start})") from None
    data = data.removeprefix("\ufeff")  # a byte-order mark, as some editors save UTF-8
    depth = nest = 0
    for ch in data:  # bounded nesting before the recursive parser sees it (strings may hold brackets: an over-count)
        if ch in "[{":
            nest += 1
            depth = max(depth, nest)
        elif ch in "]}":
            nest -= 1
    if depth > MAX_DEPTH:
        raise error(f"{source}: nested deeper than {MAX_DEPTH} levels")

    def constant(name):
        raise ValueError(f"{name} is not a JSON number")

    def unique(pairs):
        out = {}
        for k, v in pairs:
            if k in out:  # json keeps the last one without a word: a typo-sized fault
                raise _KeyTwice(k)
            out[k] = v
        return out

    try:
        return json.loads(data, parse_constant=constant, object_pairs_hook=unique)
    except _KeyTwice as e:
        raise error(f"{source}: key {str(e.args[0])[:60]!r} given twice in one object") from None
    except json.JSONDecodeError as e:
        raise error(f"{source}: not JSON ({e.msg} at line {e.lineno} column {e.colno})") from None
    except (ValueError, RecursionError) as e:  # NaN / Infinity, an integer past Python's digit limit
        raise error(f"{source}: not JSON ({str(e).splitlines()[0][:120]})") from None


def read_bytes(path: str | Path, error=None) -> bytes:
    """The bytes of the regular file at ``path``; a missing, unreadable, over-long-named one, a folder or
    anything but a regular file (a FIFO would block for ever) is ``error`` (default MtranError) naming it."""
    error = error or MtranError
    if str(path) == "":
        raise error("an empty file name")
    try:  # opened without blocking, then checked: a FIFO or a device would block the read (or never end)
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        with open(fd, "rb") as f:
            mode = os.fstat(fd).st_mode
            if stat.S_ISDIR(mode):
                raise error(f"{path}: a folder, not a file")
            if not stat.S_ISREG(mode):
                raise error(f"{str(path)[:200]}: not a regular file (a FIFO, socket or device); give a file")
            return f.read(MAX_BYTES + 1)
    except IsADirectoryError:
        raise error(f"{path}: a folder, not a file") from None
    except OSError as e:
        raise error(f"{str(path)[:200]}: cannot read ({e.strerror})") from None


def read_json(path: str | Path, error=None):
    """The decoded JSON file at ``path`` through ``read_bytes`` and ``decode_json``."""
    return decode_json(read_bytes(path, error), str(path)[:200], error)


def json_text(doc, **kw) -> str:
    """JSON text of ``doc`` with each non-finite float written as null (JSON has no NaN or Infinity: a
    generation with no valid individual has no speed; ``runfolder.read_history`` reads it back as NaN)."""
    return json.dumps(_finite(doc), allow_nan=False, **kw)


def _finite(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Mapping):  # a dict, or the settings (a read-only mapping of their JSON tree)
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x
