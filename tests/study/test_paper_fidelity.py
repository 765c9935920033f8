"""docs/paper-fidelity.md and protocols/pilot.toml agree: every value the table states, every key the pilot has."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from interfaces.compat import tomllib

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "paper-fidelity.md"
PILOT = ROOT / "protocols" / "pilot.toml"
STATUSES = {"match", "reading", "deviation", "addition"}
_ASSIGNMENT = re.compile(r"`([a-z_][a-z0-9_]*(?:\.[a-z0-9_]+)+) = ([^`]+)`")  # dotted keys only
_KEY = re.compile(r"`([a-z_][a-z0-9_]*(?:\.[a-z0-9_]+)*)(\.\*)?`")


def _leaves(table: dict[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    for key, value in table.items():
        if isinstance(value, dict):
            yield from _leaves(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def _lookup(table: dict[str, Any], dotted: str) -> Any:
    node: Any = table
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(dotted)
        node = node[part]
    return node


@pytest.fixture(scope="module")
def doc() -> str:
    return DOC.read_text()


@pytest.fixture(scope="module")
def pilot() -> dict[str, Any]:
    return tomllib.loads(PILOT.read_text())


def test_every_value_the_table_states_is_the_pilots(doc: str, pilot: dict[str, Any]) -> None:
    stated = _ASSIGNMENT.findall(doc)
    assert len(stated) > 60  # the table carries the protocol's values, not prose about them
    for key, text in stated:
        expected = tomllib.loads(f"v = {text}")["v"]
        try:
            actual = _lookup(pilot, key)
        except KeyError:
            pytest.fail(f"docs/paper-fidelity.md states `{key} = {text}`, but pilot.toml has no {key}")
        assert actual == expected, f"docs/paper-fidelity.md states {key} = {text}; pilot.toml has {actual!r}"


def test_every_key_of_the_pilot_is_in_the_table(doc: str, pilot: dict[str, Any]) -> None:
    named = {key for key, _ in _ASSIGNMENT.findall(doc)}
    wildcards = set()
    for key, star in _KEY.findall(doc):
        (wildcards if star else named).add(key)
    missing = [key for key, _ in _leaves(pilot)
               if key not in named and not any(key == w or key.startswith(w + ".") for w in wildcards)]
    assert not missing, f"pilot.toml keys not in docs/paper-fidelity.md: {missing}"


def test_every_row_has_a_status_and_a_section(doc: str) -> None:
    rows = [line for line in doc.splitlines() if re.match(r"\| \d+ \|", line)]
    assert len(rows) >= 50
    numbers = [int(line.split("|")[1]) for line in rows]
    assert numbers == list(range(1, len(rows) + 1))  # numbered once, in order
    for line in rows:
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[4] in STATUSES, line
        says = cells[2]
        assert re.search(r"\((?:II|III|IV|V)[-A-Z0-9, ]*|not stated|none|not discussed", says), line
        if cells[4] in ("reading", "deviation", "addition"):
            assert cells[5], f"row {cells[0]} ({cells[4]}) says nothing about why"


def test_the_readme_links_it() -> None:
    assert "docs/paper-fidelity.md" in (ROOT / "README.md").read_text()
