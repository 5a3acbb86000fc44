"""Do run folders hold the same generations? Compares their metrics.jsonl row by row (wall times
left out) against the first folder and prints one JSON line; used by the device scripts to check GPU
repeatability across processes and through a resume.

  python benchmarks/same_metrics.py /tmp/r1 /tmp/r2 /tmp/r3
"""

import json
import sys
from pathlib import Path

from mtran_jax.cli import script
from mtran_jax.errors import MtranError


def rows(folder: str) -> list[dict]:
    path = Path(folder) / "metrics.jsonl"
    try:
        return [{k: v for k, v in json.loads(line).items() if k != "seconds"} for line in path.read_text().splitlines()]
    except OSError as e:
        raise MtranError(f"{path}: cannot read ({e.strerror}); is {folder} a run folder?") from None
    except json.JSONDecodeError as e:
        raise MtranError(f"{path}: not JSON lines ({e.msg} at line {e.lineno})") from None


def main(folders: list[str] | None = None) -> dict:
    folders = sys.argv[1:] if folders is None else folders
    if len(folders) < 2:
        raise MtranError("give two run folders or more")
    ref, *others = [rows(f) for f in folders]
    doc = {"generations": [len(ref)] + [len(o) for o in others], "equal to the first": [o == ref for o in others]}
    print(json.dumps(doc))
    return doc


if __name__ == "__main__":
    script(main)
