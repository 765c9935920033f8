"""The import graph of interfaces/, study/ and analysis/: no cycle, and layers that point one way.

Every ``import`` and ``from ... import`` counts, at module level or inside a
function (a function-local import hides a cycle, it does not remove it). The
layers (ARCHITECTURE.md): ``interfaces`` never imports ``study`` or
``analysis``; ``analysis`` never imports ``study``.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("interfaces", "study", "analysis")
#: package -> packages of ours it must not import
FORBIDDEN = {"interfaces": ("study", "analysis"), "analysis": ("study",), "study": ()}

#: Cycles not yet broken, each with why and how it is to be broken (none left). The test below fails as
#: soon as one is gone, so an entry cannot outlive its cycle.
KNOWN_CYCLES: tuple[frozenset[str], ...] = ()


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def imported(name: str, path: Path, known: Mapping[str, Path]) -> Iterator[tuple[str, int]]:
    """The modules of ours that ``name`` imports, with the line, relative imports resolved."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            # ``from a import b`` imports the module a.b when there is one, else a name of a
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:  # ``import a.b.c`` of a name inside a module
                target = target.rpartition(".")[0]
            if target and target != name:
                yield target, node.lineno


def graph() -> dict[str, dict[str, int]]:
    known = modules()
    return {name: dict(imported(name, path, known)) for name, path in known.items()}


def cycles(edges: Mapping[str, Mapping[str, int]]) -> list[frozenset[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[frozenset[str]] = []
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(edges[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(edges[child])))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(frozenset(component))
    return found


def describe(component: frozenset[str], edges: Mapping[str, Mapping[str, int]]) -> str:
    inside = sorted(f"{a} -> {b} (line {line})" for a in component for b, line in edges[a].items() if b in component)
    return "; ".join(inside)


def test_the_walk_sees_function_local_and_relative_imports(tmp_path: Path) -> None:
    known = {"pkg": tmp_path / "pkg" / "__init__.py", "pkg.a": tmp_path / "a.py", "pkg.b": tmp_path / "b.py"}
    known["pkg.a"].write_text("def f():\n    from pkg import b\n    return b\n")
    known["pkg.b"].write_text("from . import a\nimport pkg.a.thing\n")
    assert dict(imported("pkg.a", known["pkg.a"], known)) == {"pkg.b": 2}
    assert dict(imported("pkg.b", known["pkg.b"], known)) == {"pkg.a": 2}
    edges = {"pkg": {}, "pkg.a": {"pkg.b": 2}, "pkg.b": {"pkg.a": 2}}
    assert cycles(edges) == [frozenset({"pkg.a", "pkg.b"})]
    assert describe(cycles(edges)[0], edges) == "pkg.a -> pkg.b (line 2); pkg.b -> pkg.a (line 2)"


def test_no_import_cycles() -> None:
    edges = graph()
    found = [c for c in cycles(edges) if c not in KNOWN_CYCLES]
    assert not found, "import cycles: " + " | ".join(describe(c, edges) for c in found)


def test_every_known_cycle_is_still_there() -> None:
    """A cycle broken elsewhere must leave KNOWN_CYCLES, so the exception cannot outlive it."""
    found = cycles(graph())
    assert [sorted(c) for c in KNOWN_CYCLES if c not in found] == []


def test_layers_point_one_way() -> None:
    upward = [
        f"{name} imports {target} (line {line})"
        for name, targets in graph().items()
        for target, line in targets.items()
        if target.split(".")[0] in FORBIDDEN[name.split(".")[0]]
    ]
    assert not upward, "upward imports: " + "; ".join(sorted(upward))
