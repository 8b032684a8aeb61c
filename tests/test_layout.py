"""The code's layout shows the data flow: no module imports another that imports it back."""

from __future__ import annotations

import ast
from pathlib import Path

ROOTS = {"tcidm_core": Path("tcidm_core"), "tcidm_plugins": Path("plugins")}


def _modules() -> dict[str, Path]:
    found = {}
    for package, root in ROOTS.items():
        for path in root.rglob("*.py"):
            parts = [package, *path.relative_to(root).with_suffix("").parts]
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _imports(tree: ast.AST, modules: dict[str, Path]) -> set[str]:
    """Every module this code imports, at any depth, except under `if TYPE_CHECKING:`; `from
    a import b` counts as importing `a.b` when that is a module, else `a`."""
    out: set[str] = set()
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            subs = {f"{node.module}.{a.name}" for a in node.names} & set(modules)
            out |= subs or {node.module}
        out |= _imports(node, modules)
    return out & set(modules)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles_even_through_imports_inside_functions() -> None:
    modules = _modules()
    graph = {
        name: _imports(ast.parse(path.read_text()), modules) - {name}
        for name, path in modules.items()
    }
    assert len(graph) > 100
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_package_is_listed_for_the_wheel() -> None:
    import tomllib

    listed = set(
        tomllib.loads(Path("pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join([package, *init.parent.relative_to(root).parts])
        for package, root in ROOTS.items()
        for init in root.rglob("__init__.py")
    }
    assert sorted(found - listed) == [] and sorted(listed - found) == []


MAX_LINES = 400
"""No module may grow past this (issue 20, item 6): split it by concept instead."""


def test_no_module_is_longer_than_400_lines() -> None:
    lines = {name: len(path.read_text().splitlines()) for name, path in _modules().items()}
    assert sorted(n for n, k in lines.items() if k > MAX_LINES) == []
