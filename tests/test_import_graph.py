"""The package's modules import each other without a cycle: the graph of module-level imports
(those under `if TYPE_CHECKING:` and inside functions left out) is built from the source with
`ast`, and a cycle fails the test, named module by module."""

from __future__ import annotations

import ast
from pathlib import Path

import ciliahop

PACKAGE_DIR = Path(ciliahop.__file__).parent


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _module_level_imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    found: list[ast.Import | ast.ImportFrom] = []
    pending: list[ast.stmt] = list(tree.body)
    while pending:
        node = pending.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            found.append(node)
        elif isinstance(node, ast.If) and not _is_type_checking(node):
            pending += node.body + node.orelse
        elif isinstance(node, ast.Try):
            pending += node.body + node.orelse + node.finalbody
            for handler in node.handlers:
                pending += handler.body
    return found


def _every_import(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    return [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]


def import_graph(*, deferred: bool = False) -> dict[str, set[str]]:
    """Module → the package's modules it imports at module level (`from . import x` of a
    submodule counts as importing that submodule); with `deferred`, the imports inside
    functions and under `if TYPE_CHECKING:` too."""
    read = _every_import if deferred else _module_level_imports
    paths = {_module_name(p): p for p in PACKAGE_DIR.rglob("*.py")}
    # the compiled core (`_core.pyi`) is a module too, a leaf
    modules = set(paths) | {_module_name(p) for p in PACKAGE_DIR.rglob("*.pyi")}
    graph: dict[str, set[str]] = {}
    for name, path in paths.items():
        is_package = path.name == "__init__.py"
        package = name if is_package else name.rpartition(".")[0]
        edges: set[str] = set()
        for node in read(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                base = package
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                if node.level == 0:
                    base = node.module or ""
                elif node.module:
                    base = f"{base}.{node.module}"
                submodules = [f"{base}.{alias.name}" for alias in node.names]
                targets = [m for m in submodules if m in modules] or [base]
            edges |= {t for t in targets if t in paths and t != name}
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of `graph` as [a, b, ..., a], or None (a depth-first search)."""
    done: set[str] = set()

    def visit(path: list[str]) -> list[str] | None:
        for nxt in sorted(graph.get(path[-1], ())):
            if nxt in path:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in done:
                cycle = visit([*path, nxt])
                if cycle is not None:
                    return cycle
        done.add(path[-1])
        return None

    for root in sorted(graph):
        if root not in done:
            cycle = visit([root])
            if cycle is not None:
                return cycle
    return None


def test_the_graph_sees_the_package() -> None:
    graph = import_graph()
    assert "ciliahop.config.load" in graph
    # the edges are read: load imports the checks, which import the lowering above terrain
    assert "ciliahop.config.checks" in graph["ciliahop.config.load"]
    assert {"ciliahop.lowering", "ciliahop.terrain"} <= graph["ciliahop.config.checks"]
    assert {"ciliahop.terrain", "ciliahop.config.params"} <= graph["ciliahop.lowering"]


def test_a_cycle_is_found_and_named() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_cycle(graph) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


# The only imports that point back up the layers, each deferred: the conveniences of `Params`
# (its lowering, its TOML, `with_overrides`) and names imported for type annotations alone.
DEFERRED_BACK_EDGES = {
    ("ciliahop.config.params", "ciliahop.lowering"),  # Params.to_core_dict
    ("ciliahop.config.params", "ciliahop.config.render"),  # Params.to_toml
    ("ciliahop.config.params", "ciliahop.config.load"),  # Params.with_overrides
    ("ciliahop.config.checks", "ciliahop.config.load"),  # annotations
    ("ciliahop.terrain", "ciliahop.config.params"),  # annotations
    ("ciliahop.errors", "ciliahop.api"),  # annotations
    ("ciliahop.sensors", "ciliahop.api"),  # annotations
}


def test_no_cycles_through_deferred_imports_but_the_listed_back_edges() -> None:
    graph = import_graph(deferred=True)
    for source, target in DEFERRED_BACK_EDGES:
        assert target in graph[source], f"{source} no longer imports {target}: drop the entry"
        graph[source].discard(target)
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle through a deferred import: " + " -> ".join(cycle or [])


def test_no_import_cycles() -> None:
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])
