"""The package's import graph has no two-module circles (A imports B and B imports A), counting imports at
module level and inside functions alike; imports under ``if TYPE_CHECKING:`` are type-only and not counted,
and ``from pkg import sub`` of a submodule counts as importing ``pkg.sub`` only."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "dualgraph"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST, modules: set[str], here: str, is_package: bool) -> set[str]:
    """The package modules ``tree`` imports (``from pkg import sub`` counts as ``pkg.sub`` when it is one)."""
    out: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolve against this module's package
                pkg = here.split(".") if is_package else here.split(".")[:-1]
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join([*pkg, base] if base else pkg)
            subs = {f"{base}.{a.name}" for a in node.names} & modules
            out.update(subs)
            if len(subs) < len(node.names):  # a name defined in ``base`` itself, not only its submodules
                out.add(base)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return {m for m in out if m in modules and m != here}


def import_graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for p in (SRC / PACKAGE).rglob("*.py")}
    modules = set(files)
    return {
        name: _imports(ast.parse(path.read_text(), str(path)), modules, name, path.name == "__init__.py")
        for name, path in files.items()
    }


def two_module_circles(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    return sorted({tuple(sorted((a, b))) for a, deps in graph.items() for b in deps if a in graph.get(b, ())})


def test_the_graph_sees_the_package():
    graph = import_graph()
    assert len(graph) > 50
    assert "dualgraph.physics.timeline.engine" in graph["dualgraph.physics.timeline"]
    # a function-level import counts (the evaluation imports the env inside run_episode)
    assert "dualgraph.env" in graph["dualgraph.evaluation.episodes"]


def test_detects_a_circle():
    assert two_module_circles({"a": {"b"}, "b": {"a", "c"}, "c": set()}) == [("a", "b")]


def test_no_two_module_import_circles():
    assert two_module_circles(import_graph()) == []
