"""Do run folders hold the same generations? Compares their metrics.jsonl row by row (wall times
left out) against the first folder and prints one JSON line; used by the device scripts to check GPU
repeatability across processes and through a resume.

  python benchmarks/same_metrics.py /tmp/r1 /tmp/r2 /tmp/r3
"""

import json
import sys
from pathlib import Path


def rows(folder: str) -> list[dict]:
    lines = (Path(folder) / "metrics.jsonl").read_text().splitlines()
    return [{k: v for k, v in json.loads(line).items() if k != "seconds"} for line in lines]


def main(folders: list[str]) -> dict:
    ref, *others = [rows(f) for f in folders]
    doc = {"generations": [len(ref)] + [len(o) for o in others], "equal to the first": [o == ref for o in others]}
    print(json.dumps(doc))
    return doc


if __name__ == "__main__":
    main(sys.argv[1:])
