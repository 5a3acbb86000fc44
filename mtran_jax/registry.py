"""Named JSON documents a user refers to by name: the structures (``presets/``) and the settings
presets (``settings_presets/``) the package ships, and any a script registers. ``load(name_or_path)``
takes a name first, else a path, through the one reader."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from .errors import MtranError
from .jsonfile import decode_json, read_json


class Registry:
    def __init__(self, folder: str, kind: str, error: type[MtranError] = MtranError):
        self.folder, self.kind, self.error = folder, kind, error
        self._added: dict[str, Any] = {}

    def names(self) -> list[str]:
        """Every name: the shipped ones and those registered, sorted."""
        root = resources.files("mtran_jax").joinpath(self.folder)
        shipped = [p.name[: -len(".json")] for p in root.iterdir() if p.name.endswith(".json")]
        return sorted(set(shipped) | set(self._added))

    def register(self, name: str, doc: Any) -> None:
        """``doc`` (decoded JSON) under ``name``, for this process; a shipped name is not replaced."""
        if not isinstance(name, str) or not name or "/" in name:
            raise self.error(f"{self.kind} name {name!r}: expected a plain name")
        if name in self.names() and name not in self._added:
            raise self.error(f"{self.kind} {name}: a shipped name, choose another")
        self._added[name] = doc

    def load(self, name_or_path: str | Path) -> Any:
        """The decoded JSON of a name (registered or shipped), else of a file."""
        key = str(name_or_path)
        if key in self._added:
            return self._added[key]
        if isinstance(name_or_path, str) and key in self.names():
            text = resources.files("mtran_jax").joinpath(self.folder, f"{key}.json").read_text()
            return decode_json(text, f"{self.kind} {key}", self.error)
        path = Path(name_or_path)
        try:
            exists = key != "" and (path.exists() or path.is_symlink())
        except OSError:  # a name longer than the file system allows
            exists = False
        if not exists:
            names = ", ".join(self.names())
            raise self.error(f"{key[:200] or repr(key)}: no such file and no {self.kind} of that name ({names})")
        return read_json(path, self.error)
