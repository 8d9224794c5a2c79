"""The package's layers: imports only go down, counting imports inside functions, and no module imports itself round a circle."""

from __future__ import annotations

import ast
import functools
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "selfrescue_mj"
LAYERS = ("core", "envs", "learners", "training", "viz", "experiments", "reports", "cli")
"""Bottom to top: a module may import its own layer and those before it, never one after."""
ROOT_MODULES_AT_MOST = 4
"""Modules beside ``__init__.py`` at the package root: only what every layer shares."""


@functools.cache
def modules() -> dict[str, Path]:
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def import_graph(found: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the package's modules it imports anywhere in its text (TYPE_CHECKING blocks aside)."""

    def resolve(name: str) -> str | None:
        while name and name not in found:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for name, path in found.items():
        tree = ast.parse(path.read_text())
        typing_only = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
                       for n in ast.walk(node)}
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets: set[str] = set()
        for node in ast.walk(tree):
            if id(node) in typing_only:
                continue
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*up, base] if base else up)
                targets.add(base)
                targets.update(f"{base}.{alias.name}" for alias in node.names)
        resolved = {resolve(t) for t in targets if t.startswith("selfrescue_mj")}
        # A package's own __init__ and the root (which registers the envs) are not edges.
        graph[name] = {t for t in resolved if t and t != name and t != "selfrescue_mj" and not name.startswith(t + ".")}
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    return sorted(f"{m} ({LAYERS[layer(m)]}) imports {t} ({LAYERS[layer(t)]})" for m, targets in graph.items() for t in targets
                  if layer(m) is not None and layer(t) is not None and layer(t) > layer(m))


@functools.cache
def package_graph() -> dict[str, set[str]]:
    return import_graph(modules())


def test_the_package_has_no_import_circle():
    assert circles(package_graph()) == []


def test_imports_only_go_down_the_layers():
    assert upward_imports(package_graph()) == []


def test_every_module_sits_in_a_layer_or_is_one_of_a_few_shared_at_the_root():
    found = modules()
    loose = sorted(m for m in found if m != "selfrescue_mj" and layer(m) is None)
    assert len(loose) <= ROOT_MODULES_AT_MOST, loose
    assert {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()} <= {*LAYERS, "models"}


def test_the_checks_see_a_circle_and_an_upward_import():
    graph = {"selfrescue_mj.core.a": {"selfrescue_mj.envs.b"}, "selfrescue_mj.envs.b": {"selfrescue_mj.core.a"}}
    assert circles(graph) == [["selfrescue_mj.core.a", "selfrescue_mj.envs.b"]]
    assert upward_imports(graph) == ["selfrescue_mj.core.a (core) imports selfrescue_mj.envs.b (envs)"]
