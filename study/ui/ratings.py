"""Questionnaire logic without a display: items, input handling, validation, CSV import.

:class:`QuestionnaireState` is what the pygame window
(:mod:`study.ui.questionnaire`) drives: it takes key names and clicks as
plain values, so the rules are tested without pygame. :func:`layout` places
the hit targets the window draws and clicks. :func:`import_ratings_csv` reads
a paper form typed into a CSV file.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from study.errors import ProtocolError, RatingError
from study.protocol import QUESTIONNAIRE_CONTROLS, QuestionnaireItem
from study.ui.draw import Rect, layout_row

__all__ = [
    "CONTROLS",
    "Action",
    "QuestionnaireItem",
    "QuestionnaireState",
    "RatingError",
    "Target",
    "hit",
    "import_ratings_csv",
    "layout",
    "parse_items",
]


def parse_items(
    items: Iterable[Mapping[str, Any] | QuestionnaireItem], scale: Sequence[int], step: int = 1
) -> tuple[tuple[QuestionnaireItem, ...], tuple[int, int]]:
    """Check plain questionnaire data and turn it into items and a scale.

    Parameters
    ----------
    items : iterable of mapping or QuestionnaireItem
        Each a mapping with ``key``, ``label``, ``text`` and optionally
        ``inverted``, ``anchors`` and ``definition`` (the protocol's
        ``[questionnaire].items``), or a ``study.protocol.QuestionnaireItem``.
    scale : (int, int)
        Lowest and highest rating, inclusive.
    step : int
        Spacing of the ratings (5 for the standard TLX's 0, 5, ..., 100);
        ``high - low`` must be a multiple of it.

    Raises
    ------
    ProtocolError
        Naming the bad value and what was expected.
    """
    if (
        len(scale) != 2
        or any(isinstance(v, bool) or not isinstance(v, int) for v in scale)
        or scale[0] >= scale[1]
    ):
        raise ProtocolError(f"questionnaire scale {scale!r}: expected two integers [low, high] with low < high")
    if isinstance(step, bool) or not isinstance(step, int) or step < 1 or (scale[1] - scale[0]) % step:
        raise ProtocolError(
            f"questionnaire step {step!r}: expected a positive integer dividing high - low = {scale[1] - scale[0]}"
        )
    parsed: list[QuestionnaireItem] = []
    for n, item in enumerate(items):
        if isinstance(item, QuestionnaireItem):
            parsed.append(item)
            continue
        fields = [item.get(name) for name in ("key", "label", "text")]
        if not all(isinstance(v, str) and v for v in fields):
            raise ProtocolError(f"questionnaire item {n} {item!r}: expected non-empty strings key, label and text")
        anchors = item.get("anchors")
        if anchors is not None and (len(anchors) != 2 or not all(isinstance(a, str) for a in anchors)):
            raise ProtocolError(f"questionnaire item {n} anchors {anchors!r}: expected two strings [low end, high end]")
        key, label, text = (str(v) for v in fields)
        parsed.append(QuestionnaireItem(
            key, label, text, inverted=bool(item.get("inverted", False)),
            anchors=None if anchors is None else (str(anchors[0]), str(anchors[1])),
            definition=str(item.get("definition", "")),
        ))
    keys = [item.key for item in parsed]
    if not keys or len(set(keys)) != len(keys):
        raise ProtocolError(f"questionnaire item keys {keys!r}: expected one or more unique keys")
    return tuple(parsed), (int(scale[0]), int(scale[1]))


CONTROLS = QUESTIONNAIRE_CONTROLS
"""How a rating is given: one button per value, or a scale line (:class:`QuestionnaireState`)."""


class Action(NamedTuple):
    """Something a click or tap can do: ``kind`` in {"rate", "select", "back", "next", "submit"}.

    ``item`` is the item's index (for "rate" and "select"), ``value`` the rating.
    """

    kind: str
    item: int = -1
    value: int = 0


class Target(NamedTuple):
    """A clickable rectangle and the action it triggers."""

    rect: Rect
    action: Action


class QuestionnaireState:
    """The questionnaire's state and rules; input arrives as plain values.

    Parameters
    ----------
    items : sequence of QuestionnaireItem or mapping
        The items, in the order they are asked.
    scale : (int, int)
        Lowest and highest rating, inclusive (the pilot uses 1..10, the
        standard TLX 0..100).
    step : int
        Spacing of the ratings (the standard TLX: 5).
    one_at_a_time : bool
        Show one item per page (True) or all items on one page (False).
    control : {"buttons", "slider"}
        One button per rating, or a scale line the participant taps or drags
        along (the TLX rating sheet's line with a tick at every rating).

    Notes
    -----
    Keys (names as :meth:`press` takes them): digits rate the current item
    (typed digits combine while they can still become a rating: "7", "5" is
    75 on 0..100; on 1..10 "0" is 10 and "1" then "0" also gives 10);
    "left" / "right" step the rating down / up; "up" / "down" / "tab" move
    between items on the all-items page; "enter" goes to the next item, and on
    the last item submits; "back" returns to the previous item. Submitting
    with an item unanswered shows a message naming it and goes to it.
    """

    def __init__(
        self,
        items: Sequence[QuestionnaireItem | Mapping[str, Any]],
        scale: Sequence[int] = (1, 10),
        *,
        step: int = 1,
        one_at_a_time: bool = True,
        control: str = "buttons",
    ) -> None:
        self.items, (self.low, self.high) = parse_items(items, scale, step)
        if control not in CONTROLS:
            raise ProtocolError(f"questionnaire control {control!r}: expected one of {list(CONTROLS)}")
        self.step = step
        self.control = control
        self.one_at_a_time = one_at_a_time
        self.current = 0
        self.ratings: dict[str, int | None] = {item.key: None for item in self.items}
        self.message = ""
        self.result: dict[str, int] | None = None
        self._typed = ""

    @property
    def values(self) -> range:
        """The ratings on the scale, lowest first."""
        return range(self.low, self.high + 1, self.step)

    def _scale_text(self) -> str:
        every = f" in steps of {self.step}" if self.step > 1 else ""
        return f"the scale {self.low} to {self.high}{every}"

    @property
    def done(self) -> bool:
        """True once every item is rated and the participant submitted."""
        return self.result is not None

    @property
    def is_last(self) -> bool:
        """True when the current item is the last one."""
        return self.current == len(self.items) - 1

    def value_of(self, index: int) -> int | None:
        """The rating given to item ``index`` so far, or None."""
        return self.ratings[self.items[index].key]

    def rate(self, value: int, item: int | None = None) -> None:
        """Give ``value`` to item ``item`` (default: the current one) and make it current."""
        index = self.current if item is None else item
        if value not in self.values:
            self.message = f"{value} is not on {self._scale_text()}"
            return
        self.current = index
        self.ratings[self.items[index].key] = int(value)
        self.message = ""

    def select(self, index: int) -> None:
        """Make item ``index`` current (clamped to the list)."""
        self.current = min(max(index, 0), len(self.items) - 1)
        self._typed = ""

    def next(self) -> None:
        """Go to the next item; on the last item, submit."""
        if self.is_last:
            self.submit()
        else:
            self.select(self.current + 1)

    def back(self) -> None:
        """Go to the previous item."""
        self.select(self.current - 1)

    def submit(self) -> dict[str, int] | None:
        """Validate and finish; returns the ratings, or None (with a message) if any is missing."""
        missing = [i for i, item in enumerate(self.items) if self.ratings[item.key] is None]
        if missing:
            labels = ", ".join(self.items[i].label for i in missing)
            self.message = f"Please answer: {labels}"
            self.select(missing[0])
            return None
        self.result = {key: int(value) for key, value in self.ratings.items() if value is not None}
        self.message = ""
        return self.result

    def press(self, key: str) -> None:
        """Handle one key, by name: a digit, "left", "right", "up", "down", "tab", "enter", "back"."""
        if self.done:
            return
        if len(key) == 1 and key.isdigit():
            self._digit(key)
            return
        self._typed = ""
        value = self.value_of(self.current)
        if key in ("left", "right"):
            step = self.step if key == "right" else -self.step
            if value is None:
                self.rate(self.low if step > 0 else self.high)
            else:
                self.rate(min(max(value + step, self.low), self.high))
        elif key in ("down", "tab"):
            self.select(self.current + 1)
        elif key == "up":
            self.select(self.current - 1)
        elif key == "enter":
            self.next()
        elif key == "back":
            self.back()

    def click(self, action: Action) -> None:
        """Apply the action of a clicked or tapped target."""
        if self.done:
            return
        self._typed = ""
        if action.kind == "rate":
            self.rate(action.value, action.item)
        elif action.kind == "select":
            self.select(action.item)
        elif action.kind == "back":
            self.back()
        elif action.kind == "next":
            self.next()
        elif action.kind == "submit":
            self.submit()

    def _digit(self, digit: str) -> None:
        """Combine typed digits while they can still become a rating; rate once they are one."""
        combine = self._typed and not self._typed.startswith("0")
        for typed in (self._typed + digit, digit) if combine else (digit,):
            if int(typed) in self.values:
                self.rate(int(typed))
                self._typed = typed
                return
            if any(str(v).startswith(typed) for v in self.values if v > 0):
                self._typed = typed  # "7" on 0..100 in fives: wait for "0" or "5"
                self.message = ""
                return
        if digit == "0" and 10 in self.values:
            self.rate(10)
            self._typed = ""
            return
        self.message = f"{digit} is not on {self._scale_text()}"
        self._typed = ""


def layout(state: QuestionnaireState, size: tuple[int, int]) -> dict[str, Any]:
    """Where the window draws things and what each click target does.

    Parameters
    ----------
    state : QuestionnaireState
        The questionnaire (its mode, current item and values decide the page).
    size : (int, int)
        Window width and height, pixels.

    Returns
    -------
    dict
        ``"targets"``: list of :class:`Target` (with ``control = "slider"`` the
        rating targets are touching strips along the scale line, each centred
        on its value's tick); ``"rows"``: per visible item
        ``(item index, text rectangle, first value target index)``;
        ``"message"``: the rectangle of the message line; ``"font"``: the
        base font size in pixels.
    """
    width, height = size
    margin = width // 20
    inner = width - 2 * margin
    gap = max(4, inner // (len(state.values) * 12))
    if state.control == "slider":
        gap = 0  # a scale line: touching strips, one per rating, centred on its tick
    nav_h = height // 10
    nav = Rect(0, height - margin // 2 - nav_h, width // 4, nav_h)  # y and size of the navigation buttons
    page = _one_item_page if state.one_at_a_time else _all_items_page
    return page(state, size, margin, gap, nav)


def _one_item_page(state: QuestionnaireState, size: tuple[int, int], margin: int, gap: int,
                   nav: Rect) -> dict[str, Any]:
    """:func:`layout` of the page with the current item alone, back and next (or submit) below."""
    width, height = size
    inner = width - 2 * margin
    base = height // 18
    targets: list[Target] = []
    text_rect = Rect(margin, int(height * 0.13), inner, int(height * 0.36))
    buttons_y = int(height * (0.57 if state.control == "slider" else 0.52))  # room for a definition above
    for value, rect in zip(
        state.values, layout_row(margin, buttons_y, inner, height // 7, len(state.values), gap), strict=True
    ):
        targets.append(Target(rect, Action("rate", state.current, value)))
    rows = [(state.current, text_rect, 0)]
    if state.current > 0:
        targets.append(Target(Rect(margin, nav.y, nav.w, nav.h), Action("back")))
    kind = "submit" if state.is_last else "next"
    targets.append(Target(Rect(width - margin - nav.w, nav.y, nav.w, nav.h), Action(kind)))
    message = Rect(margin, buttons_y + height // 7 + height // 12, inner, height // 12)
    return {"targets": targets, "rows": rows, "message": message, "font": base}


def _all_items_page(state: QuestionnaireState, size: tuple[int, int], margin: int, gap: int,
                    nav: Rect) -> dict[str, Any]:
    """:func:`layout` of the page with every item in a row of its own and one submit button."""
    width, height = size
    inner = width - 2 * margin
    targets: list[Target] = []
    rows: list[tuple[int, Rect, int]] = []
    top = int(height * 0.12)
    row_h = (nav.y - top - height // 14) // len(state.items)
    base = max(12, min(height // 26, row_h // 4))
    for index in range(len(state.items)):
        y = top + index * row_h
        text_rect = Rect(margin, y, inner, row_h // 2)
        targets.append(Target(text_rect, Action("select", index)))
        first = len(targets)
        button_h = int(row_h * 0.42)
        for value, rect in zip(
            state.values, layout_row(margin, y + row_h // 2, inner, button_h, len(state.values), gap), strict=True
        ):
            targets.append(Target(rect, Action("rate", index, value)))
        rows.append((index, text_rect, first))
    targets.append(Target(Rect(width - margin - nav.w, nav.y, nav.w, nav.h), Action("submit")))
    message = Rect(margin, nav.y - height // 14, inner, height // 16)
    return {"targets": targets, "rows": rows, "message": message, "font": base}


def hit(targets: Sequence[Target], x: float, y: float) -> Action | None:
    """The action of the last-drawn target under ``(x, y)``, or None."""
    for target in reversed(targets):
        if target.rect.contains(x, y):
            return target.action
    return None


def _ratings_reader(path: Path) -> csv.DictReader[str]:
    """The rows of a typed-in ratings file, its columns lower-cased; refuses a file without 'item' and 'value'."""
    text = path.read_text(encoding="utf-8-sig")
    try:
        dialect: Any = csv.Sniffer().sniff(text.splitlines()[0] if text else "", delimiters=",\t;")
    except csv.Error:
        dialect = csv.excel
    reader = csv.DictReader(text.splitlines(), dialect=dialect)
    columns = [c.strip().lower() for c in reader.fieldnames or []]
    if "item" not in columns or "value" not in columns:
        raise RatingError(
            f"ratings file {str(path)!r} has columns {reader.fieldnames!r}; expected a header with 'item' and 'value'"
        )
    reader.fieldnames = columns
    return reader


def _read_ratings(path: Path, keys: Sequence[str], scale: tuple[int, int], step: int, expected: str) -> dict[str, int]:
    """The ratings in the file's row order, checked row by row: item ``keys`` only, each once, valid values."""
    reader = _ratings_reader(path)
    found: dict[str, int] = {}
    first_row: dict[str, int] = {}
    for record in reader:
        row = reader.line_num
        key = (record.get("item") or "").strip().lower()
        raw = (record.get("value") or "").strip()
        if not key and not raw:
            continue  # blank line
        where = f"ratings file {str(path)!r} row {row}"
        if key not in keys:
            names = ", ".join(repr(k) for k in keys)
            raise RatingError(f"{where}: unknown item {key!r}; expected one of {names}")
        if key in found:
            raise RatingError(
                f"{where}: item {key!r} appears again (first in row {first_row[key]}); expected each item once"
            )
        found[key] = _rating_value(raw, key, where, scale, step, expected)
        first_row[key] = row
    return found


def _rating_value(raw: str, key: str, where: str, scale: tuple[int, int], step: int, expected: str) -> int:
    """The rating ``raw`` of item ``key`` as an int on ``scale`` (low, high) in steps of ``step``; else RatingError."""
    low, high = scale
    if not raw:
        raise RatingError(f"{where}: value for {key!r} is missing; expected {expected}")
    try:
        value = int(raw)
    except ValueError as exc:
        raise RatingError(f"{where}: value {raw!r} for {key!r} is not {expected}") from exc
    if not low <= value <= high or (value - low) % step:
        raise RatingError(f"{where}: value {value!r} for {key!r} is out of range; expected {expected}")
    return value


def import_ratings_csv(
    path: str | Path,
    items: Sequence[QuestionnaireItem | Mapping[str, Any]],
    scale: Sequence[int] = (1, 10),
    step: int = 1,
) -> dict[str, int]:
    """Read one paper questionnaire typed into a CSV (or TSV) file.

    The file has a header row with at least the columns ``item`` and
    ``value``, then one row per item (other columns, such as
    ``participant_id`` or ``condition``, are allowed and ignored)::

        item,value
        mental,7
        physical,3
        ...

    Parameters
    ----------
    path : str or Path
        The file; comma, tab or semicolon separated.
    items : sequence of QuestionnaireItem or mapping
        The protocol's questionnaire items (only their keys are used).
    scale : (int, int)
        Lowest and highest allowed rating, inclusive.
    step : int
        Spacing of the allowed ratings (5 on the standard TLX's 0..100).

    Returns
    -------
    dict
        Item key -> rating (int), in the protocol's item order.

    Raises
    ------
    RatingError
        For a missing column, an unknown or repeated item, a missing,
        non-integer or out-of-range value, or an item without a rating; the
        one-line message names the file, the row (line number) and the value.
    OSError
        When the file cannot be read.
    """
    parsed, (low, high) = parse_items(items, scale, step)
    keys = [item.key for item in parsed]
    expected = f"an integer in {low}..{high}" + (f" in steps of {step}" if step > 1 else "")
    path = Path(path)
    found = _read_ratings(path, keys, (low, high), step, expected)
    missing = [k for k in keys if k not in found]
    if missing:
        names = ", ".join(repr(k) for k in missing)
        raise RatingError(
            f"ratings file {str(path)!r} has no rating for {names}; expected one row per item, each {expected}"
        )
    return {key: found[key] for key in keys}
