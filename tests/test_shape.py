"""The package's shape: short functions, no records in the tree."""

import ast
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_no_function_in_the_package_is_over_60_lines():
    long = []
    for path in sorted((ROOT / "mtran_jax").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > 60:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n} lines)")
    assert not long, long


def test_no_module_in_the_package_is_over_400_lines():
    long = [
        f"{p.relative_to(ROOT)} ({n})"
        for p in (ROOT / "mtran_jax").rglob("*.py")
        if (n := len(p.read_text().splitlines())) > 400
    ]
    assert not long, long


def test_the_tree_holds_tools_tests_fixtures_and_docs_only():
    try:
        files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return  # not a git checkout (an unpacked source archive): nothing to count
    files = files.split()
    assert len(files) <= 194, len(files)  # the package's seven parts and their faces included
    kinds = ("mtran_jax/", "tests/", "benchmarks/", "experiments/", "docs/", ".ci/")
    top = {"README.md", "pyproject.toml", ".gitignore"}
    assert [f for f in files if not f.startswith(kinds) and f not in top] == []
    # results a doc shows are small artefacts beside it; no run folders, logs or archives
    assert [f for f in files if f.endswith((".tgz", ".tar.gz", ".log", ".jsonl", ".gif", ".mp4"))] == []
    assert [f for f in files if f.startswith("docs/") and (ROOT / f).stat().st_size > 400_000] == []
