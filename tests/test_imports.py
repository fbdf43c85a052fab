"""The import graph of cmg_ompl has no circle: read from the source with ast, imports inside functions counted;
none either with the type-only imports (under `if TYPE_CHECKING:`) counted too, as the schema (problem) imports no
physics that would import it back."""

from __future__ import annotations

import ast
from pathlib import Path

import cmg_ompl

PACKAGE = Path(cmg_ompl.__file__).resolve().parent


def module_names() -> dict[str, Path]:
    """Every module of the package by dotted name (a package by its own name, for its __init__.py)."""
    names = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = ("cmg_ompl", *path.relative_to(PACKAGE).with_suffix("").parts)
        names[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return names


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return isinstance(test, ast.Name) and test.id == "TYPE_CHECKING" or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.AST, type_only: bool) -> list[ast.Import | ast.ImportFrom]:
    """The import statements of a module, those under `if TYPE_CHECKING:` only with type_only."""
    found, stack = [], [tree]
    while stack:
        node = stack.pop()
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child) and not type_only:
                stack.extend(child.orelse)
            elif isinstance(child, (ast.Import, ast.ImportFrom)):
                found.append(child)
            else:
                stack.append(child)
    return found


def imported(name: str, path: Path, modules: dict[str, Path], type_only: bool = False) -> set[str]:
    """The package's modules that module `name` imports (`from X import y`: X.y where that is a module, else X)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    edges = set()
    for node in _imports(ast.parse(path.read_text(), str(path)), type_only):
        if isinstance(node, ast.Import):
            edges.update(alias.name for alias in node.names if alias.name in modules)
            continue
        base = package.split(".")[:len(package.split(".")) - node.level + 1] if node.level else []
        origin = ".".join([*base, *([node.module] if node.module else [])])
        for alias in node.names:
            target = f"{origin}.{alias.name}"
            edges.add(target if target in modules else origin)
    return {edge for edge in edges if edge in modules and edge != name}


def import_graph(type_only: bool = False) -> dict[str, set[str]]:
    """Each module's imports of the package's modules (with type_only, those under TYPE_CHECKING too)."""
    modules = module_names()
    return {name: imported(name, path, modules, type_only) for name, path in modules.items()}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One circle through each strongly connected component of more than one module (Tarjan's algorithm)."""
    index, low, on_stack, stack, components = {}, {}, set(), [], []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for child in sorted(graph[node]):
            if child not in index:
                visit(child)
                low[node] = min(low[node], low[child])
            elif child in on_stack:
                low[node] = min(low[node], index[child])
        if low[node] == index[node]:
            component = []
            while not component or component[-1] != node:
                component.append(stack.pop())
                on_stack.discard(component[-1])
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def test_the_graph_is_read():
    graph = import_graph()
    assert "cmg_ompl.contacts" in graph["cmg_ompl.integrate"]
    assert "cmg_ompl.qp" in graph["cmg_ompl.mechanics"]
    assert "cmg_ompl.problem" not in graph["cmg_ompl.equilibrium"]       # type-only
    assert "cmg_ompl.problem" in import_graph(type_only=True)["cmg_ompl.equilibrium"]


def test_circles_are_found():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_the_import_graph_has_no_circle():
    assert circles(import_graph()) == []


def test_not_even_type_only_imports_close_a_circle():
    assert circles(import_graph(type_only=True)) == []
