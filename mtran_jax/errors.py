"""The one exception type users see: a clear one-line message, no traceback; and reading a user's
JSON file through it."""

import json
from pathlib import Path


class MtranError(Exception):
    """Bad input (configuration, settings, options, checkpoint): one line, names where."""


class ConfigurationError(MtranError):
    """An impossible or malformed module configuration."""


def read_json(path: str | Path):
    """The decoded JSON file at ``path``; a missing, unreadable or malformed one is an MtranError naming it."""
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise MtranError(f"{path}: cannot read ({e.strerror})") from None
    except UnicodeDecodeError:
        raise MtranError(f"{path}: not a text file") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise MtranError(f"{path}: not JSON ({e.msg} at line {e.lineno})") from None
