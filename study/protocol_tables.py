"""The study layer's protocol tables, one frozen dataclass each (read by :mod:`study.protocol`).

Each field is one TOML key, made with :func:`~study.protocol_schema.toml_key`:
its check (type, range, conversion) and its default (none: required). A new
key of a table is a new field here; :data:`TABLES` names the top-level ones.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from interfaces.types import Intent
from study.protocol_schema import (
    Check,
    Context,
    Invalid,
    Table,
    boolean,
    integer,
    mapping,
    number,
    numbers,
    points,
    rects,
    string,
    strings,
    tables,
    toml_key,
)

__all__ = [
    "TABLES",
    "CalibrationSpec",
    "QuestionnaireItem",
    "QuestionnaireSpec",
    "RoomSpec",
    "SafetySpec",
    "StudySpec",
    "TaskSpec",
]

_PHASES = ("start", "reached_table", "picked_bottle", "returned")
_INTENTS = tuple(i.value for i in Intent)


@dataclass(frozen=True, slots=True, kw_only=True)
class StudySpec(Table):
    """``[study]``: name, the conditions and how they are ordered."""

    name: str = toml_key(string())
    description: str = toml_key(string(empty=True), "")
    conditions: tuple[str, ...] = toml_key(strings())
    counterbalancing: str = toml_key(string(choices=("balanced-latin-square",)))
    control_rate_hz: float = toml_key(number(minimum=1.0, strict=False, maximum=200.0, unit="Hz"))


def _intents() -> Check:
    names = strings(choices=_INTENTS)
    expected = f"all five intents {list(_INTENTS)}, each once, in prompt order"

    def run(value: Any, ctx: Context, where: str) -> tuple[Intent, ...]:
        got = names.convert(value, ctx, where)
        if len(got) != len(_INTENTS):
            raise Invalid(expected)
        return tuple(Intent(n) for n in got)

    return Check(expected, run)


@dataclass(frozen=True, slots=True, kw_only=True)
class CalibrationSpec(Table):
    """``[calibration]``: what is prompted and captured before the conditions.

    ``window_samples`` (= round(window_s * sample_rate_hz), 45 in the pilot) is
    the resampled length of every window the classifier is trained on.
    """

    intents: tuple[Intent, ...] = toml_key(_intents())
    samples_per_intent: int = toml_key(integer(minimum=2, maximum=1000))
    window_s: float = toml_key(number(maximum=10.0, unit="s"))
    sample_rate_hz: float = toml_key(number(maximum=1000.0, unit="Hz"))
    countdown_s: float = toml_key(number(strict=False, maximum=60.0, unit="s"))
    rest_between_samples_s: float = toml_key(number(strict=False, maximum=60.0, unit="s"))
    method: str = toml_key(string())
    cv_folds: int = toml_key(integer(minimum=2, maximum=100), 5)

    @property
    def window_samples(self) -> int:
        return round(self.window_s * self.sample_rate_hz)

    @property
    def n_windows(self) -> int:
        return self.samples_per_intent * len(self.intents)

    def cross_checks(self) -> Iterator[tuple[str, Any, str]]:
        if self.cv_folds > self.samples_per_intent:
            yield "cv_folds", self.cv_folds, f"at most samples_per_intent ({self.samples_per_intent})"
        if self.window_samples < 2:
            yield "window_s", self.window_s, "a window of at least 2 samples at sample_rate_hz"


def _phase_key() -> Check:
    return Check(
        "one key (a single character, not SPACE)",
        lambda v, ctx, where: _single_key(v),
    )


def _single_key(value: Any) -> str:
    if not isinstance(value, str) or len(value) != 1 or value == " ":
        raise Invalid("one key (a single character, not SPACE: SPACE is the emergency stop)")
    return value


def _phases() -> Check:
    names = strings(choices=_PHASES)
    expected = f"exactly {list(_PHASES)}"

    def run(value: Any, ctx: Context, where: str) -> tuple[str, ...]:
        try:
            got: tuple[str, ...] = names.convert(value, ctx, where)
        except Invalid:
            raise Invalid(expected) from None
        if got != _PHASES:
            raise Invalid(expected)
        return got

    return Check(expected, run)


@dataclass(frozen=True, slots=True, kw_only=True)
class TaskSpec(Table):
    """``[task]``: the navigation task's phases, timeout and route (m)."""

    phases: tuple[str, ...] = toml_key(_phases())
    timeout_s: float = toml_key(number(maximum=3600.0, unit="s"))
    pickup_s: float = toml_key(number(strict=False, maximum=600.0, unit="s"), 0.0)
    route_out: tuple[tuple[float, float], ...] = toml_key(points(), ())
    route_back: tuple[tuple[float, float], ...] = toml_key(points(), ())
    waypoint_radius: float = toml_key(number(maximum=5.0, unit="m"), 0.3)
    phase_keys: Mapping[str, str] = toml_key(
        mapping(_phase_key(), names=_PHASES[1:]), factory=lambda: MappingProxyType({})
    )

    def cross_checks(self) -> Iterator[tuple[str, Any, str]]:
        keys = list(self.phase_keys.values())
        if len(set(keys)) != len(keys):
            yield "phase_keys", dict(self.phase_keys), "a different key for each phase"


def _identifier() -> Check:
    return Check(
        "a snake_case identifier",
        lambda v, ctx, where: v if isinstance(v, str) and v.isidentifier() else _raise("a snake_case identifier"),
    )


def _raise(expected: str) -> Any:
    raise Invalid(expected)


@dataclass(frozen=True, slots=True)
class QuestionnaireItem(Table):
    """One rating item: ``key`` in the data, ``label`` in plots, ``text`` shown."""

    key: str = toml_key(_identifier())
    label: str = toml_key(string())
    text: str = toml_key(string())
    inverted: bool = toml_key(boolean())


def _scale() -> Check:
    expected = "[low, high] integers with low < high"

    def run(value: Any, ctx: Context, where: str) -> tuple[int, int]:
        ok = (
            isinstance(value, list)
            and len(value) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
            and value[0] < value[1]
        )
        if not ok:
            raise Invalid(expected)
        return (value[0], value[1])

    return Check(expected, run)


def _two_strings() -> Check:
    expected = "two strings [low end, high end]"

    def run(value: Any, ctx: Context, where: str) -> tuple[str, str]:
        if not isinstance(value, list) or len(value) != 2 or not all(isinstance(a, str) for a in value):
            raise Invalid(expected)
        return (value[0], value[1])

    return Check(expected, run)


@dataclass(frozen=True, slots=True, kw_only=True)
class QuestionnaireSpec(Table):
    """``[questionnaire]``: the items, the scale (inclusive) and the wording."""

    scale: tuple[int, int] = toml_key(_scale())
    items: tuple[QuestionnaireItem, ...] = toml_key(tables(QuestionnaireItem, what="{key, label, text, inverted} tables"))
    instructions: str = toml_key(string(), "Please rate the control method you just used.")
    anchors: tuple[str, str] = toml_key(_two_strings(), ("Very low", "Very high"))

    def cross_checks(self) -> Iterator[tuple[str, Any, str]]:
        keys = [item.key for item in self.items]
        if len(set(keys)) != len(keys):
            yield "items", keys, "distinct keys"

    def check(self, ratings: Mapping[str, int]) -> dict[str, int]:
        """Validate a full set of answers; return them as ``{key: int}`` in item order.

        Raises
        ------
        RatingError
            If an item is missing, unknown, not an integer, or off the scale.
        """
        from study.errors import RatingError

        keys = [item.key for item in self.items]
        unknown = sorted(set(ratings) - set(keys))
        if unknown:
            raise RatingError(f"unknown questionnaire item(s) {unknown!r}: expected items {keys}")
        lo, hi = self.scale
        out: dict[str, int] = {}
        for k in keys:
            if k not in ratings:
                raise RatingError(f"rating for {k!r} is missing: expected an integer {lo}..{hi}")
            value = ratings[k]
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise RatingError(f"rating {k}={value!r} is out of range: expected an integer {lo}..{hi}")
            out[k] = int(value)
        return out


@dataclass(frozen=True, slots=True, kw_only=True)
class SafetySpec(Table):
    """``[safety]``: the gate's watchdog and ramp, and when the robot link counts as lost.

    Every key is required: a walker's safety settings are never silent defaults.
    """

    watchdog_s: float = toml_key(number(maximum=5.0, unit="s"))
    max_linear_accel: float = toml_key(number(maximum=10.0, unit="m/s^2"))
    odometry_timeout_s: float = toml_key(number(maximum=10.0, unit="s"))
    odometry_startup_s: float = toml_key(number(maximum=60.0, unit="s"))

    def cross_checks(self) -> Iterator[tuple[str, Any, str]]:
        if self.odometry_startup_s < self.odometry_timeout_s:
            yield "odometry_startup_s", self.odometry_startup_s, f"at least odometry_timeout_s ({self.odometry_timeout_s:g} s)"


@dataclass(frozen=True, slots=True, kw_only=True)
class RoomSpec(Table):
    """``[room]``: the study room seen from above (m, rad); see ``interfaces.stretch.room``."""

    size: tuple[float, float] = toml_key(numbers(2, unit="m", positive=True))
    start: tuple[float, float, float] = toml_key(numbers(3, unit="x, y m and yaw rad"))
    start_radius: float = toml_key(number(unit="m"))
    table_stop: tuple[float, float] = toml_key(numbers(2, unit="m"))
    table_radius: float = toml_key(number(unit="m"))
    near_miss_m: float = toml_key(number(strict=False, unit="m"))
    obstacles: tuple[tuple[float, float, float, float], ...] = toml_key(rects(), ())

    def cross_checks(self) -> Iterator[tuple[str, Any, str]]:
        width, depth = self.size
        for name, point in (("start", self.start[:2]), ("table_stop", self.table_stop)):
            if not (0 <= point[0] <= width and 0 <= point[1] <= depth):
                yield name, list(point), f"a point inside the room (0..{width:g}, 0..{depth:g})"


#: The study layer's top-level tables -> their dataclass (``conditions`` and ``robot`` are read elsewhere).
TABLES: dict[str, type[Table]] = {
    "study": StudySpec,
    "calibration": CalibrationSpec,
    "task": TaskSpec,
    "questionnaire": QuestionnaireSpec,
    "safety": SafetySpec,
    "room": RoomSpec,
}
