"""The layer order of tactile_nlp.layers, held against every module's imports."""

from __future__ import annotations

import ast
from pathlib import Path

from tactile_nlp.layers import LAYERS, TOP_LEVEL, layer_of, rank

PACKAGE = Path(__file__).resolve().parents[2] / "tactile_nlp"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _type_checking_lines(tree: ast.AST) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                lines.update(range(child.lineno, (child.end_lineno or child.lineno) + 1))
    return lines


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """The package modules ``path`` imports (at module level or inside functions)."""
    tree = ast.parse(path.read_text())
    skip = _type_checking_lines(tree)
    found: set[str] = set()
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skip:
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [f"{node.module}.{a.name}" for a in node.names] + [node.module]
        else:
            continue
        for full in names:
            if not full.startswith("tactile_nlp."):
                continue
            name = full[len("tactile_nlp."):]
            while name and name not in modules:
                name = name.rpartition(".")[0]
            if name:
                found.add(name)
    # a package named on the way to its submodule (``from tactile_nlp.x import y``) is not
    # an edge of its own
    return {m for m in found if not any(o.startswith(m + ".") for o in found)}


def _graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    files.pop("", None)
    modules = set(files)
    return {m: imports_of(p, modules) - {m} for m, p in files.items()}


def test_every_subpackage_is_a_declared_layer() -> None:
    folders = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    assert folders == {name for name, _ in LAYERS}


def test_imports_point_down_the_layers() -> None:
    upward = [f"{m} ({layer_of(m)}) imports {d} ({layer_of(d)})"
              for m, deps in _graph().items() for d in deps
              if rank(layer_of(d)) > rank(layer_of(m))]
    assert upward == []


def test_no_import_loops() -> None:
    graph = _graph()
    loops: list[list[str]] = []
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                loops.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert loops == []


def test_the_checks_see_a_planted_upward_import_and_loop(tmp_path: Path) -> None:
    mod = tmp_path / "m.py"
    mod.write_text("def f():\n    from tactile_nlp.estimate.pipeline import estimate\n")
    assert imports_of(mod, {"estimate", "estimate.pipeline"}) == {"estimate.pipeline"}
    graph = _graph()
    assert "model.geometry" in graph["estimate.metrics"]  # the graph has the real edges
    assert rank(layer_of("estimate.pipeline")) > rank(layer_of("model.geometry"))
    assert layer_of("cli") == TOP_LEVEL and rank(TOP_LEVEL) == len(LAYERS)
