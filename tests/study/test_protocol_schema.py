"""The declarative table reader: one dataclass field per key, every problem collected."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from study.protocol_schema import Context, Table, boolean, integer, number, resolve, string, tables, toml_key


@dataclass(frozen=True, slots=True, kw_only=True)
class _Item(Table):
    key: str = toml_key(string())
    weight: int = toml_key(integer(minimum=0, maximum=5), 1)


@dataclass(frozen=True, slots=True, kw_only=True)
class _Example(Table):
    rate_hz: float = toml_key(number(maximum=100.0, unit="Hz"))
    when: str = toml_key(string(choices=("after_all", "after_each")), "after_each")
    enabled: bool = toml_key(boolean(), True)
    items: tuple[_Item, ...] = toml_key(tables(_Item), ())

    def cross_checks(self) -> Iterator[tuple[str, Any, str]]:
        if not self.enabled and self.items:
            yield "enabled", self.enabled, "true when items are given"


def _ctx() -> Context:
    return Context(Path("x.toml"))


def test_a_table_resolves_with_defaults_marked() -> None:
    ctx = _ctx()
    got = resolve(_Example, {"rate_hz": 20, "items": [{"key": "a"}]}, "ex", ctx)
    assert ctx.problems == []
    assert got == _Example(rate_hz=20.0, items=(_Item(key="a"),))
    marks = {(r.table, r.key): r.default for r in ctx.resolved}
    assert marks == {("ex", "rate_hz"): False, ("ex", "when"): True, ("ex", "enabled"): True,
                     ("ex", "items"): False, ("ex.items[0]", "key"): False, ("ex.items[0]", "weight"): True}


def test_every_problem_is_collected_with_file_table_and_key() -> None:
    ctx = _ctx()
    table = {"rate_hz": 500, "wen": "after_all", "items": [{"key": "a", "wieght": 2}, {"weight": 9}]}
    assert resolve(_Example, table, "ex", ctx) is None
    assert ctx.problems == [
        "x.toml: [ex] has unknown key 'wen' (did you mean 'when'?); "
        "expected keys ['rate_hz', 'when', 'enabled', 'items']",
        "x.toml: [ex].rate_hz = 500: expected a number > 0 and <= 100 (Hz)",
        "x.toml: [ex.items[0]] has unknown key 'wieght' (did you mean 'weight'?); expected keys ['key', 'weight']",
        "x.toml: [ex.items[1]] is missing key 'key' (expected a non-empty string)",
        "x.toml: [ex.items[1]].weight = 9: expected an integer >= 0 and <= 5",
    ]


def test_cross_checks_and_non_tables() -> None:
    ctx = _ctx()
    assert resolve(_Example, {"rate_hz": 1, "enabled": False, "items": [{"key": "a"}]}, "ex", ctx) is None
    assert ctx.problems == ["x.toml: [ex].enabled = False: expected true when items are given"]
    ctx = _ctx()
    assert resolve(_Example, [1, 2], "ex", ctx) is None
    assert ctx.problems == ["x.toml: [ex] is [1, 2]: expected a table"]


def test_bools_are_not_numbers_and_numbers_not_bools() -> None:
    ctx = _ctx()
    assert resolve(_Example, {"rate_hz": True, "enabled": 1}, "ex", ctx) is None
    assert ctx.problems == [
        "x.toml: [ex].rate_hz = True: expected a number > 0 and <= 100 (Hz)",
        "x.toml: [ex].enabled = 1: expected true or false",
    ]
