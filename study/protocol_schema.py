"""Declarative protocol tables: a frozen dataclass per table, its fields say how they are read.

A table of the study layer (``[study]``, ``[calibration]``, ``[task]``,
``[questionnaire]`` and its items, ``[safety]``, ``[room]``) is a dataclass
whose fields are made with :func:`toml_key`: the field's name is the TOML key, its
metadata the check (type, range, conversion) and its default (none: the key is
required). :func:`resolve` reads one TOML table into such a dataclass:

1. a value that is not a table is refused;
2. every key the dataclass does not declare is refused, naming the nearest
   valid key (``watchdog_secs`` -> did you mean ``watchdog_s``?);
3. every declared key is checked (or takes its default, marked as such);
4. the instance's own :meth:`Table.cross_checks` run (fields of one table
   that must agree, e.g. ``cv_folds <= samples_per_intent``).

Problems are collected, not raised one at a time, so ``tacnav protocol check``
can list them all; each resolved value is recorded with whether it came from
the file or from the default. Adding a key to a table is adding one field to
its dataclass (and a default, for older protocol files to keep loading).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, TypeVar

from interfaces.config_table import did_you_mean

__all__ = [
    "Check",
    "Context",
    "Invalid",
    "Resolved",
    "Table",
    "boolean",
    "integer",
        "mapping",
    "number",
    "numbers",
    "points",
    "rects",
    "resolve",
    "string",
    "strings",
    "tables",
    "toml_key",
]


class Invalid(ValueError):
    """A value does not pass its check; ``args[0]`` says what was expected."""


class _Reported(Exception):
    """A nested table failed; its problems are already in the context."""


class Resolved(NamedTuple):
    """One resolved value: its table (``"safety"``), key, value and whether it is the default."""

    table: str
    key: str
    value: Any
    default: bool


@dataclass
class Context:
    """Where problems and resolved values of one protocol file are collected."""

    file: Path
    problems: list[str] = field(default_factory=list)
    resolved: list[Resolved] = field(default_factory=list)

    def problem(self, message: str) -> None:
        """Record one problem (the file name is prefixed)."""
        self.problems.append(f"{self.file}: {message}")

    def bad_value(self, table: str, key: str, value: Any, expected: str) -> None:
        self.problem(f"[{table}].{key} = {value!r}: expected {expected}")

    def unknown_key(self, table: str, name: str, names: list[str]) -> None:
        where = f"[{table}] has unknown key {name!r}" if table else f"unknown table [{name}]"
        self.problem(f"{where}{did_you_mean(name, names)}; expected {'keys' if table else 'tables'} {names}")


@dataclass(frozen=True, slots=True)
class Check:
    """How one key's value is checked and converted.

    Attributes
    ----------
    expected : str
        What a good value is, for the messages ("a number > 0").
    convert : callable
        ``convert(value, ctx, where)`` returns the value to store, or raises
        :class:`Invalid` (``where`` names the key's place, for nested tables).
    """

    expected: str
    convert: Callable[[Any, Context, str], Any]


class Table:
    """Base of the table dataclasses: override :meth:`cross_checks` for rules across fields."""

    __slots__ = ()

    def cross_checks(self) -> Iterator[tuple[str, Any, str]]:
        """Yield ``(key, value, expected)`` for each rule across this table's fields that fails."""
        return iter(())


def toml_key(
    check: Check, default: Any = dataclasses.MISSING, *, factory: Callable[[], Any] | None = None, doc: str = ""
) -> Any:
    """A dataclass field read from the TOML key of the same name.

    ``default`` (an immutable value) or ``factory`` (makes one) for an optional
    key; neither: the key is required.
    """
    meta = {"check": check, "doc": doc}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    if default is dataclasses.MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


def _default(f: dataclasses.Field[Any]) -> Any:
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


if TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T", bound="DataclassInstance")


def resolve(cls: type[T], table: Any, where: str, ctx: Context) -> T | None:
    """Read one TOML table into ``cls``; None (and problems in ``ctx``) when it does not fit.

    Parameters
    ----------
    cls : dataclass type
        A :class:`Table` whose fields were made with :func:`toml_key`.
    table : object
        The parsed TOML value.
    where : str
        The table's name in messages (``"calibration"``, ``"questionnaire.items[2]"``).
    ctx : Context
    """
    if not isinstance(table, Mapping):
        ctx.problem(f"[{where}] is {table!r}: expected a table")
        return None
    declared = [f for f in dataclasses.fields(cls) if "check" in f.metadata]
    names = [f.name for f in declared]
    ok = True
    for name in sorted(set(table) - set(names), key=str):
        ctx.unknown_key(where, name, names)
        ok = False
    values: dict[str, Any] = {}
    for f in declared:
        check: Check = f.metadata["check"]
        if f.name not in table:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                ctx.problem(f"[{where}] is missing key {f.name!r} (expected {check.expected})")
                ok = False
            else:
                values[f.name] = _default(f)
                ctx.resolved.append(Resolved(where, f.name, values[f.name], True))
            continue
        raw = table[f.name]
        try:
            values[f.name] = check.convert(raw, ctx, f"{where}.{f.name}")
        except Invalid as exc:
            ctx.bad_value(where, f.name, raw, str(exc.args[0]) if exc.args else check.expected)
            ok = False
            continue
        except _Reported:
            ok = False
            continue
        ctx.resolved.append(Resolved(where, f.name, values[f.name], False))
    if not ok:
        return None
    instance = cls(**values)
    failed = False
    if isinstance(instance, Table):
        for name, value, expected in instance.cross_checks():
            ctx.bad_value(where, name, value, expected)
            failed = True
    return None if failed else instance


# -- checks -------------------------------------------------------------------------


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _simple(expected: str, ok: Callable[[Any], bool], convert: Callable[[Any], Any]) -> Check:
    def run(value: Any, ctx: Context, where: str) -> Any:
        if not ok(value):
            raise Invalid(expected)
        return convert(value)

    return Check(expected, run)


def number(*, minimum: float = 0.0, strict: bool = True, maximum: float | None = None, unit: str = "") -> Check:
    """A finite number ``> minimum`` (``>=`` when not ``strict``), at most ``maximum``; stored as float."""
    expected = f"a number {'>' if strict else '>='} {minimum:g}" + (
        f" and <= {maximum:g}" if maximum is not None else ""
    )
    expected += f" ({unit})" if unit else ""

    def ok(v: Any) -> bool:
        return (
            _is_number(v)
            and (v > minimum if strict else v >= minimum)
            and (maximum is None or v <= maximum)
        )

    return _simple(expected, ok, float)


def integer(*, minimum: int = 1, maximum: int | None = None) -> Check:
    """A whole number in ``minimum..maximum``."""
    expected = f"an integer >= {minimum}" + (f" and <= {maximum}" if maximum is not None else "")
    return _simple(
        expected,
        lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= minimum and (maximum is None or v <= maximum),
        int,
    )


def boolean() -> Check:
    """``true`` or ``false``."""
    return _simple("true or false", lambda v: isinstance(v, bool), bool)


def string(*, choices: tuple[str, ...] | None = None, empty: bool = False) -> Check:
    """A string (non-empty unless ``empty``), one of ``choices`` when given."""
    expected = f"one of {list(choices)}" if choices else ("a string" if empty else "a non-empty string")

    def ok(v: Any) -> bool:
        return isinstance(v, str) and (empty or bool(v)) and (choices is None or v in choices)

    return _simple(expected, ok, str)


def strings(*, choices: tuple[str, ...] | None = None, unique: bool = True) -> Check:
    """A non-empty list of non-empty strings (distinct, from ``choices``); stored as a tuple."""
    expected = ("a list of distinct strings" if unique else "a list of strings") + (
        f" from {list(choices)}" if choices else ""
    )

    def run(value: Any, ctx: Context, where: str) -> tuple[str, ...]:
        if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
            raise Invalid(expected)
        if unique and len(set(value)) != len(value):
            raise Invalid(expected)
        if choices is not None:
            bad = next((v for v in value if v not in choices), None)
            if bad is not None:
                raise Invalid(f"{expected}; {bad!r} is not one{did_you_mean(bad, choices)}")
        return tuple(value)

    return Check(expected, run)


def numbers(n: int, *, unit: str = "", positive: bool = False) -> Check:
    """A list of exactly ``n`` finite numbers; stored as a tuple of floats."""
    expected = f"a list of {n} {'positive ' if positive else ''}numbers" + (f" ({unit})" if unit else "")
    return _simple(
        expected,
        lambda v: isinstance(v, list)
        and len(v) == n
        and all(_is_number(c) and (not positive or c > 0) for c in v),
        lambda v: tuple(float(c) for c in v),
    )


def points() -> Check:
    """A list of ``[x, y]`` pairs (m); stored as a tuple of float pairs."""
    pair = numbers(2)
    expected = "a list of [x, y] pairs of numbers, m"

    def run(value: Any, ctx: Context, where: str) -> tuple[tuple[float, float], ...]:
        if not isinstance(value, list):
            raise Invalid(expected)
        try:
            return tuple(pair.convert(p, ctx, where) for p in value)
        except Invalid:
            raise Invalid(expected) from None

    return Check(expected, run)


def rects() -> Check:
    """A list of ``[x_min, y_min, x_max, y_max]`` rectangles with min < max (m)."""
    four = numbers(4)
    expected = "a list of [x_min, y_min, x_max, y_max] with x_min < x_max and y_min < y_max, m"

    def run(value: Any, ctx: Context, where: str) -> tuple[tuple[float, ...], ...]:
        if not isinstance(value, list):
            raise Invalid(expected)
        out = []
        for i, r in enumerate(value):
            try:
                rect = four.convert(r, ctx, where)
            except Invalid:
                raise Invalid(f"{expected} (item {i} is {r!r})") from None
            if not (rect[0] < rect[2] and rect[1] < rect[3]):
                raise Invalid(f"{expected} (item {i} is {r!r})")
            out.append(rect)
        return tuple(out)

    return Check(expected, run)


def mapping(value: Check, *, names: tuple[str, ...] | None = None) -> Check:
    """A table of name -> value (names from ``names`` when given); stored read-only."""
    from types import MappingProxyType

    expected = f"a table of name -> {value.expected}" + (f" with names from {list(names)}" if names else "")

    def run(table: Any, ctx: Context, where: str) -> Mapping[str, Any]:
        if not isinstance(table, Mapping):
            raise Invalid(expected)
        out = {}
        for name, v in table.items():
            if names is not None and name not in names:
                raise Invalid(f"{expected}; {name!r} is not one{did_you_mean(name, names)}")
            try:
                out[name] = value.convert(v, ctx, f"{where}.{name}")
            except Invalid as exc:
                raise Invalid(f"{expected}; {name} = {v!r} is not {exc.args[0]}") from None
        return MappingProxyType(out)

    return Check(expected, run)


def tables(cls: type, *, what: str = "tables") -> Check:
    """A non-empty list of tables, each read with :func:`resolve` into ``cls``; stored as a tuple."""
    expected = f"a non-empty list of {what}"

    def run(value: Any, ctx: Context, where: str) -> tuple[Any, ...]:
        if not isinstance(value, list) or not value:
            raise Invalid(expected)
        out = [resolve(cls, entry, f"{where}[{i}]", ctx) for i, entry in enumerate(value)]
        if any(item is None for item in out):
            raise _Reported
        return tuple(out)

    return Check(expected, run)
