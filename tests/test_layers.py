"""The layers hold (issue 10, "Must show"): ``sim`` ← ``ident`` ← ``pipelines`` one way, and
no circle among the modules' imports, both counting the imports inside functions (a lazy
import hides a circle from the interpreter, not from the design).

The import graph is read from the sources with :mod:`ast` (nothing is imported): every
``import``/``from … import`` outside ``if TYPE_CHECKING:`` blocks, relative imports resolved,
``from pkg import name`` taken as the submodule when ``pkg/name.py`` exists.
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("ptoid", "sim", "ident", "pipelines")
#: a package may import only from itself and the ones listed (the layers)
ALLOWED = {"sim": {"sim"}, "ident": {"ident", "sim"}, "pipelines": {"pipelines", "ident", "sim"},
           "ptoid": {"ptoid", "sim", "ident", "pipelines"}}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in (REPO / pkg).rglob("*.py"):
            parts = list(p.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = p
    return out


MODULES = _modules()


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _imports(name: str, path: Path) -> tuple[set[str], set[str]]:
    """(top-level imports, all imports) of a module, as project module names."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    top: set[str] = set()
    every: set[str] = set()

    def add(target: str, level_top: bool) -> None:
        if target.split(".")[0] not in PACKAGES:
            return
        every.add(target)
        if level_top:
            top.add(target)

    def visit(node: ast.AST, level_top: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for c in child.orelse:
                    visit(c, level_top)
                continue
            inner = level_top and not isinstance(
                child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
            if isinstance(child, ast.Import):
                for a in child.names:
                    add(a.name, level_top)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    anchor = base[:len(base) - (child.level - 1)] if child.level > 1 else base
                    mod = ".".join(anchor + ([child.module] if child.module else []))
                else:
                    mod = child.module or ""
                for a in child.names:
                    sub = f"{mod}.{a.name}"
                    add(sub if sub in MODULES else mod, level_top)
            visit(child, inner)

    visit(tree, True)
    return top, every


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def test_the_layers_import_one_way() -> None:
    bad = sorted(f"{m} imports {t}" for m, (_top, every) in GRAPH.items() for t in every
                 if t.split(".")[0] not in ALLOWED[m.split(".")[0]])
    assert not bad, "\n".join(bad)


def test_no_import_circles() -> None:
    # edges to the imported module (a module's own ancestors excluded: importing a.b.c
    # runs a and a.b first, which is not a circle through c)
    edges: dict[str, set[str]] = {}
    for m, (_top, every) in GRAPH.items():
        ancestors = {".".join(m.split(".")[:i]) for i in range(1, m.count(".") + 1)}
        edges[m] = {t for t in every if t in MODULES and t != m and t not in ancestors}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:  # Tarjan
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            strong(v)
    assert not cycles, "import circles: " + "; ".join(" ↔ ".join(c) for c in cycles)


def test_the_graph_is_read() -> None:
    """The reader sees real edges (a guard against a parser that finds nothing)."""
    assert "ident.signal_table" in GRAPH["pipelines.analyse"][0]
    assert "sim.layout" in GRAPH["sim.model"][0]
    assert "ident.fit" in GRAPH["pipelines.analyse"][1]  # inside a function
    assert len(MODULES) > 100
