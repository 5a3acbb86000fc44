"""The package's parts import one way, down docs/design.md's table, with no circle between files."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "mtran_jax"
# each part and the parts it may import (the ground: the top-level modules, importable by all)
MAY_IMPORT = {
    "__main__": {"cli"},  # ``python -m mtran_jax``
    "cli": {"run", "analysis", "sim", "optim", "model", "robot"},
    "run": {"analysis", "sim", "optim", "model", "robot"},
    "analysis": {"sim", "model", "robot"},
    "sim": {"model", "robot"},
    "optim": {"model", "robot"},
    "model": {"robot"},
    "robot": set(),
}


def modules() -> dict[str, Path]:
    return {".".join(p.relative_to(PACKAGE).with_suffix("").parts): p for p in PACKAGE.rglob("*.py")}


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package's modules ``name`` imports, at any depth of its code (lazy imports count)."""
    package = name.split(".")[:-1]  # an __init__ module too: its package is the name less "__init__"
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.ImportFrom) or node.level == 0:
            continue
        base = package[: len(package) - node.level + 1] + (node.module.split(".") if node.module else [])
        for alias in node.names:
            target = ".".join([*base, alias.name])
            out.add(target if target in known else ".".join(base))
    return {t for t in out if t in known or f"{t}.__init__" in known} - {name}


def part(name: str) -> str:
    return name.split(".")[0] if "." in name or name == "__main__" else "ground"


def test_parts_import_down_the_table():
    mods = modules()
    wrong = []
    for name, path in mods.items():
        for target in imports(name, path, set(mods)):
            src, dst = part(name), part(target)
            if dst not in ("ground", src) and dst not in MAY_IMPORT.get(src, set()):
                wrong.append(f"{name} -> {target}")
    assert wrong == []


def test_no_circle_between_files():
    mods = modules()
    graph = {n: {t if t in mods else f"{t}.__init__" for t in imports(n, p, set(mods))} for n, p in mods.items()}
    state: dict[str, int] = {}

    def visit(n, path):
        state[n] = 1
        for t in graph.get(n, ()):
            if state.get(t) == 1:
                raise AssertionError(" -> ".join([*path[path.index(t) :], t]))
            if t not in state:
                visit(t, [*path, t])
        state[n] = 2

    for n in graph:
        if n not in state:
            visit(n, [n])


def test_the_check_sees_an_upward_import(tmp_path):
    """The graph reader finds a relative import inside a function (what the tests above rely on)."""
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from ..run import runner\n")
    assert imports("sim.m", f, {"run.runner", "sim.m"}) == {"run.runner"}
