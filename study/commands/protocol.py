"""``tacnav protocol check FILE``: every resolved value of a protocol, defaults marked; non-zero on any problem."""

from __future__ import annotations

import argparse
import enum
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

HELP = "check a protocol file: print every resolved value (defaults marked), exit 3 on any problem"

#: Exit code of a protocol with problems (study.cli: 3 = protocol or configuration).
EXIT_PROBLEMS = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    check = sub.add_parser("check", help="check FILE and print its resolved values",
                           description="check FILE and print its resolved values")
    check.add_argument("file", type=Path, metavar="FILE", help="protocol file, e.g. protocols/pilot.toml")


def format_value(value: Any) -> str:
    """A resolved value as TOML would write it (tuples as lists, Enums as their value)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, enum.Enum):
        return format_value(value.value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, int | float):
        return repr(value)
    if value is None:
        return "(none)"
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {format_value(v)}" for k, v in value.items()) + " }" if value else "{}"
    if isinstance(value, Sequence):
        if value and all(hasattr(v, "__dataclass_fields__") for v in value):
            return f"({len(value)} tables, below)"
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return repr(value)


def render(resolved: Sequence[Any]) -> list[str]:
    """Lines: one ``[table]`` header per table, then ``  key = value`` (``(default)`` marked)."""
    groups: dict[str, list[Any]] = {}
    for entry in resolved:
        groups.setdefault(entry.table, []).append(entry)
    roots: list[str] = []
    for table in groups:
        root = table.split(".")[0].split("[")[0]
        if root not in roots:
            roots.append(root)

    first = {table: i for i, table in enumerate(groups)}

    def order(table: str) -> tuple[int, int, int]:
        root = table.split(".")[0].split("[")[0]
        return roots.index(root), 0 if table == root else 1, first[table]

    lines = []
    for table in sorted(groups, key=order):
        lines.append(f"[{table}]")
        width = max(len(e.key) for e in groups[table])
        for e in groups[table]:
            mark = "  (default)" if e.default else ""
            lines.append(f"  {e.key.ljust(width)} = {format_value(e.value)}{mark}")
    return lines


def run(args: argparse.Namespace) -> int:
    import sys

    from study.protocol import inspect_protocol

    report = inspect_protocol(args.file)
    sha = f" (sha256 {report.protocol.sha256})" if report.protocol is not None else ""
    print(f"protocol {report.path}{sha}")
    for line in render(report.resolved):
        print(line)
    if report.ok:
        print("ok: no problems")
        return 0
    print(f"{len(report.problems)} problem(s):", file=sys.stderr)
    for problem in report.problems:
        print(f"problem: {problem}", file=sys.stderr)
    return EXIT_PROBLEMS
