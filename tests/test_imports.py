"""No import cycle between the modules of ``attgym/`` (deferred imports included).

The graph is read from the sources with :mod:`ast`, not by importing anything: every
``import`` and ``from ... import`` statement counts, at module level and inside functions
or ``if TYPE_CHECKING:`` blocks alike, since a deferred import that closes a loop is a
cycle that merely has not bitten yet.

How an import becomes an edge ``a -> b`` (the rules this test enforces):

- ``import attgym.x.y`` and ``from attgym.x.y import name`` give the edge to the module
  ``attgym.x.y``; ``from attgym.x import y`` where ``attgym/x/y.py`` (or ``attgym/x/y/``)
  exists gives the edge to the submodule ``attgym.x.y`` instead. Relative imports are
  resolved the same way.
- A package's ``__init__`` is a module like any other: it is the node ``attgym.x``. An
  import of ``attgym.x.y`` does *not* count as an import of ``attgym.x`` (Python runs the
  parent's ``__init__`` first, but a package's ``__init__`` that re-exports its submodules
  is the package's public face, not a dependency of them). So a package ``__init__`` may
  re-export from its submodules, and those submodules must then never import from the
  package itself: a leaf module that imports ``attgym`` (or ``attgym.x``) for a name that
  ``attgym/__init__.py`` re-exports closes a cycle; import the defining module instead.
- Modules found at run time are declared below (:data:`DYNAMIC`): ``attgym.cli`` imports
  every module of ``attgym.commands`` whose name does not start with ``_`` with
  :mod:`pkgutil`; those modules share helpers through ``attgym.commands._common``, never
  through ``attgym.cli``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import attgym

PACKAGE_DIR = Path(attgym.__file__).resolve().parent
PACKAGE = PACKAGE_DIR.name


def _modules() -> dict[str, tuple[Path, bool]]:
    """Module name -> (source file, is a package ``__init__``)."""
    out: dict[str, tuple[Path, bool]] = {}
    for p in sorted(PACKAGE_DIR.rglob("*.py")):
        parts = list(p.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        out[".".join(parts)] = (p, is_pkg)
    return out


MODULES = _modules()

#: Imports made at run time that ``ast`` cannot see: importer -> imported modules.
DYNAMIC: dict[str, set[str]] = {
    f"{PACKAGE}.cli": {
        m
        for m in MODULES
        if m.startswith(f"{PACKAGE}.commands.") and not m.rsplit(".", 1)[1].startswith("_")
    },
}


def _targets(node: ast.Import | ast.ImportFrom, module: str, is_pkg: bool) -> set[str]:
    if isinstance(node, ast.Import):
        return {a.name for a in node.names}
    if node.level:
        base = module.split(".") if is_pkg else module.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    out = set()
    for a in node.names:
        sub = f"{target}.{a.name}"
        out.add(sub if sub in MODULES else target)
    return out


def import_graph() -> dict[str, set[str]]:
    """``module -> modules of attgym it imports`` (every import statement, any depth)."""
    graph: dict[str, set[str]] = {}
    for name, (path, is_pkg) in MODULES.items():
        edges: set[str] = set(DYNAMIC.get(name, ()))
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import | ast.ImportFrom):
                edges |= {t for t in _targets(node, name, is_pkg) if t in MODULES}
        edges.discard(name)
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle ``[a, b, ..., a]`` of ``graph``, or None (iterative depth-first search)."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    for root in sorted(graph):
        if state.get(root):
            continue
        stack: list[tuple[str, list[str]]] = [(root, sorted(graph[root]))]
        path = [root]
        state[root] = 1
        while stack:
            node, todo = stack[-1]
            if not todo:
                stack.pop()
                path.pop()
                state[node] = 2
                continue
            nxt = todo.pop(0)
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if not state.get(nxt):
                state[nxt] = 1
                path.append(nxt)
                stack.append((nxt, sorted(graph[nxt])))
    return None


def test_graph_sees_the_package():
    graph = import_graph()
    assert f"{PACKAGE}.cli" in graph and f"{PACKAGE}.envs" in graph
    # a few edges the rules must produce
    assert f"{PACKAGE}.commands._common" in graph[f"{PACKAGE}.cli"]
    assert f"{PACKAGE}.io" in graph[f"{PACKAGE}.commands._common"]
    assert f"{PACKAGE}.commands.plan" in graph[f"{PACKAGE}.cli"]


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle between attgym modules: " + " -> ".join(cycle or [])
