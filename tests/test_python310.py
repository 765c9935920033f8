"""The package and its tests stay importable on Python 3.10 (the Stretch 3's Ubuntu 22.04).

The 3.11 run of the suite cannot see a 3.11-only import (it works there), and
the 3.10 run stops at collection on the first one. This test reads every
source file and names each use of a standard-library name that 3.10 lacks,
so either run points at the line. ``interfaces/compat.py`` is the one place
allowed to import them.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("interfaces", "study", "analysis", "tests")
COMPAT = ROOT / "interfaces" / "compat.py"

#: module -> names it has only since Python 3.11; ``None``: the whole module.
NEW_IN_311: dict[str, frozenset[str] | None] = {
    "tomllib": None,
    "datetime": frozenset({"UTC"}),
    "enum": frozenset({"StrEnum", "ReprEnum", "verify", "EnumCheck", "global_enum"}),
    "typing": frozenset({"Self", "LiteralString", "Never", "assert_never", "reveal_type", "TypeVarTuple", "Unpack"}),
    "asyncio": frozenset({"TaskGroup", "timeout", "Runner"}),
}


#: ``try: ... except* ...`` (3.11's syntax; on 3.10 ``ast.parse`` itself refuses it).
_TRY_STAR: tuple[type, ...] = (ast.TryStar,) if hasattr(ast, "TryStar") else ()


def python311_uses(source: str) -> list[tuple[int, str]]:
    """(line, what) for every 3.11-only import, attribute or ``except*`` in ``source``."""
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [
                (node.lineno, f"import {a.name}")
                for a in node.names
                if a.name in NEW_IN_311 and NEW_IN_311[a.name] is None
            ]
        elif isinstance(node, ast.ImportFrom) and node.module in NEW_IN_311:
            names = NEW_IN_311[node.module]
            found += [
                (node.lineno, f"from {node.module} import {a.name}")
                for a in node.names
                if names is None or a.name in names
            ]
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            names = NEW_IN_311.get(node.value.id)
            if names is not None and node.attr in names:
                found.append((node.lineno, f"{node.value.id}.{node.attr}"))
        elif isinstance(node, _TRY_STAR):
            found.append((node.lineno, "except*"))
    return sorted(found)


def test_the_rule_sees_each_kind_of_311_only_use() -> None:
    source = "import tomllib\nfrom datetime import UTC\nimport datetime\nx = datetime.UTC\nfrom typing import Self\n"
    assert [what for _, what in python311_uses(source)] == [
        "import tomllib", "from datetime import UTC", "datetime.UTC", "from typing import Self",
    ]
    assert python311_uses("from interfaces.compat import tomllib\nfrom datetime import timezone\n") == []


@pytest.mark.parametrize("package", PACKAGES)
def test_no_python311_only_names_outside_compat(package: str) -> None:
    offences = [
        f"{path.relative_to(ROOT)}:{line}: {what} (3.11 only; import it from interfaces.compat or use timezone.utc)"
        for path in sorted((ROOT / package).rglob("*.py"))
        if path != COMPAT
        for line, what in python311_uses(path.read_text(encoding="utf-8"))
    ]
    assert offences == []
