"""The package's import graph: no cycles between sqpnav's modules, no library import of the CLI.

The graph is read from the source (every ``import``/``from ... import`` of a
``sqpnav`` module, at any depth, including imports inside functions), so a
lazy import cannot hide a cycle. Imports under ``if TYPE_CHECKING:`` are
left out: they never run.
"""

from __future__ import annotations

import ast
from pathlib import Path

import sqpnav

PKG = Path(sqpnav.__file__).parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(name: str, modules: set[str]) -> str | None:
    """The longest prefix of ``name`` that is a module of the package."""
    while name:
        if name in modules:
            return name
        name = name.rpartition(".")[0]
    return None


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _imports(path: Path, name: str, modules: set[str]) -> set[str]:
    tree = ast.parse(path.read_text())
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = _resolve(alias.name, modules)
                if target:
                    found.add(target)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for alias in node.names:  # `from pkg import submodule` imports the submodule
                target = _resolve(f"{mod}.{alias.name}", modules) or _resolve(mod, modules)
                if target:
                    found.add(target)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    found.discard(name)
    return found


def _graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for p in PKG.rglob("*.py")}
    modules = set(files)
    graph = {}
    for name, path in files.items():
        deps = _imports(path, name, modules)
        # importing a.b.c runs a/__init__ and a/b/__init__ first
        graph[name] = {d for d in deps if not name.startswith(d + ".")}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def test_the_graph_is_read():
    graph = _graph()
    assert "sqpnav.planner" in graph or "sqpnav.planner.planner" in graph
    assert "sqpnav.cli.demo" in graph["sqpnav.cli.main"]
    # the detector itself finds a planted cycle
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle_between_modules():
    cycles = _cycles(_graph())
    assert not cycles, f"import cycles inside sqpnav: {cycles}"


def _package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph between top-level subpackages and modules (``sqpnav.sim``, ``sqpnav.sqp``)."""

    def top(name: str) -> str:
        return ".".join(name.split(".")[:2])

    out: dict[str, set[str]] = {}
    for m, deps in graph.items():
        a = top(m)
        out.setdefault(a, set()).update(top(d) for d in deps if top(d) != a)
    return out


def test_no_import_cycle_between_subpackages():
    """A layered tree: e.g. the chance-constraint mathematics (sqpnav.risk) below the
    planner, iterative risk allocation (sqpnav.iterative_risk) above it, the simulator's
    adapters of the planners in sqpnav.sim, above sqpnav.baselines."""
    packages = _package_graph(_graph())
    cycles = _cycles(packages)
    assert not cycles, f"import cycles between sqpnav's subpackages: {cycles}"
    below = {  # a few layers the design names, checked explicitly
        "sqpnav.risk": {"sqpnav.planner", "sqpnav.sqp", "sqpnav.qp", "sqpnav.prediction"},
        "sqpnav.terms": {"sqpnav.planner", "sqpnav.sqp", "sqpnav.qp", "sqpnav.solvers"},
        "sqpnav.baselines": {"sqpnav.sim"},
        "sqpnav.solvers": {"sqpnav.planner", "sqpnav.sqp"},
    }
    for low, highs in below.items():
        assert not packages[low] & highs, f"{low} imports {sorted(packages[low] & highs)}"
    assert "sqpnav.planner" in packages["sqpnav.iterative_risk"]
    # the detector works on packages too
    assert _cycles(_package_graph({"p.a.x": {"p.b.y"}, "p.b.y": {"p.a.z"}, "p.a.z": set()}))


def test_library_code_never_imports_the_command_line():
    graph = _graph()
    bad = sorted(
        f"{m} -> {d}"
        for m, deps in graph.items()
        if not m.startswith("sqpnav.cli")
        for d in deps
        if d == "sqpnav.cli" or d.startswith("sqpnav.cli.")
    )
    assert not bad, f"library modules that import the command line: {bad}"
