"""The import graph of the three packages has no cycle and no upward edge.

The layering is ``sa_envs <- sa_agents <- baselines``: ``sa_envs`` imports neither of the
others, ``sa_agents`` never imports ``baselines``. Every ``import`` / ``from ... import``
counts, at module level or inside a function (a lazy import still ties the modules
together), and a cycle between modules is refused whatever the layers.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sa_envs", "sa_agents", "baselines")
#: What each package may import from the others.
ALLOWED = {"sa_envs": set(), "sa_agents": {"sa_envs"}, "baselines": {"sa_envs", "sa_agents"}}


def _modules() -> dict[str, Path]:
    """Module name -> file, for every ``.py`` file of the three packages."""
    mods = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            mods[".".join(parts)] = path
    return mods


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest prefix of dotted ``name`` that is one of ``modules``."""
    parts = name.split(".")
    while parts:
        cand = ".".join(parts)
        if cand in modules:
            return cand
        parts.pop()
    return None


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The modules of the three packages that ``module`` imports, anywhere in its file
    (``from pkg import name`` counts as ``pkg.name`` where that is a module, else ``pkg``)."""
    is_pkg = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".")
                anchor = anchor if is_pkg else anchor[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            names = [f"{base}.{a.name}" for a in node.names] + [base]
            names = [n for n in names[:-1] if n in modules] or [base]
        else:
            continue
        for name in names:
            target = _resolve(name, modules)
            if target is not None and target != module:
                found.add(target)
    return found


def import_graph() -> dict[str, set[str]]:
    modules = _modules()
    return {m: imports_of(m, p, modules) for m, p in modules.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of modules (first == last), or ``None``."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_graph_sees_module_and_function_level_imports():
    graph = import_graph()
    assert "sa_envs.core.platform" in graph["baselines.compare.validation"]  # module level
    assert "baselines.compare.streams" in graph["baselines.methods"]  # inside a function
    assert "sa_agents.wrappers" in graph["sa_agents.situation.oracle"]  # inside a function


def test_no_upward_import():
    upward = sorted(
        f"{m} imports {t}"
        for m, targets in import_graph().items()
        for t in targets
        if (src := m.split(".")[0]) != (dst := t.split(".")[0]) and dst not in ALLOWED[src]
    )
    assert not upward, "\n".join(upward)


def test_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, " -> ".join(cycle)


@pytest.mark.parametrize(
    "graph, cycle",
    [
        ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, ["a", "b", "c", "a"]),
        ({"a": {"b"}, "b": {"c"}, "c": set()}, None),
        ({"a": {"b", "c"}, "b": {"c"}, "c": set()}, None),  # a diamond is no cycle
    ],
)
def test_find_cycle(graph, cycle):
    assert find_cycle(graph) == cycle
