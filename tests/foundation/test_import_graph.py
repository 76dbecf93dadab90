"""The packages' import graph: layers point down, and no module cycle.

Layers, bottom to top: ``teleopit_envs`` <- ``teleopit_agents`` <- ``teleopit_teleop`` <- ``benchmarks``
<- ``teleopit`` (the CLI, which dispatches to every package, the benchmarks included). A module may import
its own package and the packages below it, never one above.

The graph is read from the source with :mod:`ast`; nothing is imported. An edge is any import statement
(module level, inside a function, under ``if TYPE_CHECKING``), an ``importlib.import_module`` /
``importlib.util.find_spec`` / ``__import__`` call with a constant name, and any string constant that
names a project module exactly or as ``"module:attr"`` (the CLI's dispatch table, Gymnasium entry points).
``from pkg import name`` is an edge to ``pkg.name`` when that is a module, else to ``pkg``. Importing a
module also runs its packages' ``__init__``; those implicit edges are not counted (every submodule would
be in a cycle with its package).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYERS = {"teleopit_envs": 0, "teleopit_agents": 1, "teleopit_teleop": 2, "benchmarks": 3, "teleopit": 4}

_IMPORT_CALLS = {"import_module", "find_spec", "__import__"}


@dataclass(frozen=True)
class Edge:
    source: str  # importing module
    target: str  # imported module
    line: int
    local: bool  # inside a function

    def __str__(self) -> str:
        path = self.source.replace(".", "/")
        where = "function-local" if self.local else "module level"
        return f"{self.source} -> {self.target} ({path}.py:{self.line}, {where})"


def project_modules(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` file of the layered packages."""
    modules = {}
    for package in LAYERS:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest project module that ``name`` (``a.b.c`` or ``a.b:attr``) names or lies inside."""
    parts = name.split(":", 1)[0].split(".")
    while parts:
        if ".".join(parts) in modules:
            return ".".join(parts)
        parts.pop()
    return None


def _names(node: ast.AST, module: str, is_package: bool) -> list[str]:
    """The dotted names ``node`` imports (``from a import b`` gives ``a.b``; resolved later to a or a.b)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if isinstance(node, ast.ImportFrom):
        base = node.module or ""
        if node.level:
            package = module.split(".") if is_package else module.split(".")[:-1]
            package = package[: len(package) - (node.level - 1)]
            base = ".".join(package + ([node.module] if node.module else []))
        return [f"{base}.{alias.name}" for alias in node.names]
    if isinstance(node, ast.Call):
        func = node.func
        called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
        arg = node.args[0] if node.args else None
        if called in _IMPORT_CALLS and isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            return [arg.value]
    return []


def module_edges(module: str, path: Path, modules: dict[str, Path]) -> list[Edge]:
    """Every import edge out of one module (see the module docstring for what counts)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_package = path.name == "__init__.py"
    edges: dict[str, Edge] = {}

    def add(name: str, line: int, local: bool) -> None:
        target = _resolve(name, modules)
        if target is not None and target != module and target not in edges:
            edges[target] = Edge(module, target, line, local)

    def visit(node: ast.AST, local: bool) -> None:
        for name in _names(node, module, is_package):
            add(name, node.lineno, local)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and _is_module_string(node.value, modules):
            add(node.value, node.lineno, local)
        inner = local or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        for child in ast.iter_child_nodes(node):
            visit(child, inner)

    visit(tree, False)
    return list(edges.values())


def _is_module_string(text: str, modules: dict[str, Path]) -> bool:
    """``"pkg.mod"`` or ``"pkg.mod:attr"`` naming a project module exactly (not prose, not a file path)."""
    name, _, attr = text.partition(":")
    return name in modules and "." in name and (not attr or attr.isidentifier())


def import_graph(root: Path = ROOT) -> dict[str, list[Edge]]:
    modules = project_modules(root)
    return {m: module_edges(m, p, modules) for m, p in modules.items()}


def upward_edges(graph: dict[str, list[Edge]]) -> list[Edge]:
    """Edges into a higher layer's package."""

    def layer(module: str) -> int:
        return LAYERS[module.split(".")[0]]

    return [e for edges in graph.values() for e in edges if layer(e.target) > layer(e.source)]


def cycles(graph: dict[str, list[Edge]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[frozenset[str]] = []
    for start, out in graph.items():
        if start in index:
            continue
        work = [(start, iter(out))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                t = child.target
                if t not in index:
                    index[t] = low[t] = len(index)
                    stack.append(t)
                    on_stack.add(t)
                    work.append((t, iter(graph[t])))
                elif t in on_stack:
                    low[node] = min(low[node], index[t])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    m = stack.pop()
                    on_stack.discard(m)
                    component.add(m)
                    if m == node:
                        break
                if len(component) > 1:
                    found.append(frozenset(component))
    return found


def describe(component: frozenset[str], graph: dict[str, list[Edge]]) -> str:
    edges = sorted(str(e) for m in component for e in graph[m] if e.target in component)
    return " + ".join(sorted(component)) + ":\n      " + "\n      ".join(edges)


@pytest.fixture(scope="module")
def graph() -> dict[str, list[Edge]]:
    return import_graph()


def test_no_module_imports_a_higher_layer(graph):
    up = upward_edges(graph)
    assert not up, "imports into a higher layer (" + " <- ".join(LAYERS) + "):\n  " + "\n  ".join(map(str, up))


def test_no_import_cycles(graph):
    found = cycles(graph)
    assert not found, "import cycles:\n" + "\n".join(f"  cycle {describe(c, graph)}" for c in found)


# ----------------------------------------------------------------------------- the walker itself
def _tree(tmp_path: Path, files: dict[str, str]) -> dict[str, list[Edge]]:
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    for package in LAYERS:
        (tmp_path / package).mkdir(exist_ok=True)
        (tmp_path / package / "__init__.py").touch()
    return import_graph(tmp_path)


def test_walker_sees_local_imports_import_strings_and_cycles(tmp_path):
    g = _tree(
        tmp_path,
        {
            "teleopit_envs/a.py": "def f():\n    from teleopit_teleop import b\n",
            "teleopit_envs/c.py": "import importlib\nimportlib.import_module('teleopit_agents.d')\n",
            "teleopit_envs/e.py": "ENTRY = 'teleopit_envs.f:Thing'\nDOC = 'see teleopit_teleop.b for more'\n",
            "teleopit_envs/f.py": "from .e import ENTRY\n",
            "teleopit_teleop/b.py": "from teleopit_envs.a import f\n",
            "teleopit_agents/d.py": "X = 1\n",
        },
    )
    up = sorted((e.source, e.target, e.local) for e in upward_edges(g))
    assert up == [("teleopit_envs.a", "teleopit_teleop.b", True), ("teleopit_envs.c", "teleopit_agents.d", False)]
    assert sorted(map(sorted, cycles(g))) == [
        ["teleopit_envs.a", "teleopit_teleop.b"],
        ["teleopit_envs.e", "teleopit_envs.f"],  # the entry-point string and the relative import
    ]
