"""Do run folders hold the same generations? Compares their metrics.jsonl row by row (wall times
left out) against the first folder and prints one JSON line; used by the device scripts to check GPU
repeatability across processes and through a resume.

  python benchmarks/same_metrics.py /tmp/r1 /tmp/r2 /tmp/r3
"""

from pathlib import Path

from mtran_jax.cli import Parser, script
from mtran_jax.errors import MtranError
from mtran_jax.jsonfile import json_text
from mtran_jax.run.folder import read_history


def rows(folder: str) -> list[dict]:
    path = Path(folder) / "metrics.jsonl"
    if not path.is_file():
        raise MtranError(f"{folder}: not a run folder (no metrics.jsonl)")
    return [{k: v for k, v in row.items() if k != "seconds"} for row in read_history(path)]


def main(argv: list[str] | None = None) -> dict:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="*", help="run folders; the first is the reference")
    folders = ap.parse_args(argv).folders
    if len(folders) < 2:
        raise MtranError("give two run folders or more")
    ref, *others = [rows(f) for f in folders]
    doc = {"generations": [len(ref)] + [len(o) for o in others], "equal to the first": [o == ref for o in others]}
    print(json_text(doc))
    return doc


if __name__ == "__main__":
    script(main)
