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
    "OPTIONAL_TABLES",
    "QUESTIONNAIRE_CONTROLS",
    "QUESTIONNAIRE_TIMINGS",
    "SPLITS",
    "TABLES",
    "TLX_SUBSCALES",
    "CalibrationSpec",
    "ParticipantField",
    "ParticipantsSpec",
    "QuestionnaireItem",
    "QuestionnaireSpec",
    "RoomSpec",
    "SafetySpec",
    "StudySpec",
    "TaskSpec",
]

_PHASES = ("start", "reached_table", "picked_bottle", "returned")
_INTENTS = tuple(i.value for i in Intent)
SPLITS = ("paper", "nested-cv")
"""``[calibration].split``: the paper's 80/20 split, or nested cross-validation on all windows."""
QUESTIONNAIRE_CONTROLS = ("buttons", "slider")
"""``[questionnaire].control``: one button per rating, or a scale line."""
QUESTIONNAIRE_TIMINGS = ("after_all", "after_each")
"""``[questionnaire].when``: ratings after all trials (the paper) or after each."""
TLX_SUBSCALES = ("mental", "physical", "temporal", "performance", "effort", "frustration")
"""The NASA-TLX subscales' keys (the default of ``[questionnaire].tlx_items``)."""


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

    ``tactile_model`` is not a key of ``[calibration]``: it is the tactile
    decoder's ``[conditions.tactile].model`` (``"paper"`` when the study has
    no tactile condition), filled in by :func:`study.protocol.load_protocol`,
    so the calibration trains what the decoder will read.

    ``split`` is how the accuracy shown at calibration is measured and what
    the session uses, for the paper's model (``tactile_model = "paper"``):
    ``"paper"`` (Section III-B: shuffle, train on 80 % of the windows, 160 of
    200, report the accuracy on the other 40; the model trained on the 160
    drives the trial) or ``"nested-cv"`` (train on all windows; the accuracy
    is ``cv_folds``-fold cross-validation of the whole training, search
    included). The responsive model (``tactile_model = "responsive"``) does
    not read it: it is always trained on all windows and reports its hold
    classifier's grouped 5-fold out-of-fold accuracy (report ``split`` =
    ``"grouped-cv"``; :func:`study.calibration.train_and_report`).
    """

    intents: tuple[Intent, ...] = toml_key(_intents())
    samples_per_intent: int = toml_key(integer(minimum=2, maximum=1000))
    window_s: float = toml_key(number(maximum=10.0, unit="s"))
    sample_rate_hz: float = toml_key(number(maximum=1000.0, unit="Hz"))
    countdown_s: float = toml_key(number(strict=False, maximum=60.0, unit="s"))
    rest_between_samples_s: float = toml_key(number(strict=False, maximum=60.0, unit="s"))
    method: str = toml_key(string())
    cv_folds: int = toml_key(integer(minimum=2, maximum=100), 5)
    tactile_model: str = "paper"
    split: str = toml_key(string(choices=SPLITS), "paper")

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
        if self.split == "paper" and self.samples_per_intent < 5:
            yield ("samples_per_intent", self.samples_per_intent,
                   "at least 5 with split = 'paper' (one test window per intent in the 20 %)")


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


def _two_strings() -> Check:
    expected = "two strings [low end, high end]"

    def run(value: Any, ctx: Context, where: str) -> tuple[str, str]:
        if not isinstance(value, list) or len(value) != 2 or not all(isinstance(a, str) for a in value):
            raise Invalid(expected)
        return (value[0], value[1])

    return Check(expected, run)


def _two_strings_or_none() -> Check:
    pair = _two_strings()
    return Check(pair.expected, lambda v, ctx, where: None if v is None else pair.convert(v, ctx, where))


@dataclass(frozen=True, slots=True)
class QuestionnaireItem(Table):
    """One rating item: ``key`` in the data, ``label`` in plots, ``text`` shown.

    ``anchors`` are the words at the ends of this item's scale (None: the
    questionnaire's); ``definition`` is the longer explanation shown under the
    question (the TLX rating scale definitions).
    """

    key: str = toml_key(_identifier())
    label: str = toml_key(string())
    text: str = toml_key(string())
    inverted: bool = toml_key(boolean())
    anchors: tuple[str, str] | None = toml_key(_two_strings_or_none(), None)
    definition: str = toml_key(string(empty=True), "")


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


@dataclass(frozen=True, slots=True, kw_only=True)
class QuestionnaireSpec(Table):
    """``[questionnaire]``: the items, the scale (inclusive) and its step, the wording, when and how it is asked.

    ``when``: ``"after_all"`` (the paper: after all trials, one questionnaire
    per condition in run order) or ``"after_each"``. ``control``: number
    buttons or a scale line. ``tlx_items``: the items that are NASA-TLX
    subscales (default: the items named as the standard ones,
    :data:`TLX_SUBSCALES`); ``pairwise_weights``: after each condition's
    ratings, the pairwise comparisons of those subscales (the weighted TLX).
    """

    scale: tuple[int, int] = toml_key(_scale())
    items: tuple[QuestionnaireItem, ...] = toml_key(
        tables(QuestionnaireItem, what="{key, label, text, inverted} tables")
    )
    instructions: str = toml_key(string(), "Please rate the control method you just used.")
    anchors: tuple[str, str] = toml_key(_two_strings(), ("Very low", "Very high"))
    step: int = toml_key(integer(minimum=1, maximum=1000), 1)
    control: str = toml_key(string(choices=QUESTIONNAIRE_CONTROLS), "buttons")
    when: str = toml_key(string(choices=QUESTIONNAIRE_TIMINGS), "after_all")
    tlx_items: tuple[str, ...] | None = toml_key(strings(), None)
    pairwise_weights: bool = toml_key(boolean(), False)

    @property
    def tlx_subscales(self) -> tuple[QuestionnaireItem, ...]:
        """The items that are NASA-TLX subscales, in item order."""
        names = TLX_SUBSCALES if self.tlx_items is None else self.tlx_items
        return tuple(item for item in self.items if item.key in names)

    def cross_checks(self) -> Iterator[tuple[str, Any, str]]:
        keys = [item.key for item in self.items]
        if len(set(keys)) != len(keys):
            yield "items", keys, "distinct keys"
        if (self.scale[1] - self.scale[0]) % self.step:
            yield "step", self.step, f"a step dividing high - low = {self.scale[1] - self.scale[0]}"
        if self.tlx_items is not None and not set(self.tlx_items) <= set(keys):
            yield "tlx_items", list(self.tlx_items), f"a list of distinct item keys from {keys}"
        if self.pairwise_weights and len(self.tlx_subscales) < 2:
            yield "pairwise_weights", self.pairwise_weights, "false unless tlx_items names two or more items"

    def check(self, ratings: Mapping[str, int]) -> dict[str, int]:
        """Validate a full set of answers; return them as ``{key: int}`` in item order.

        Raises
        ------
        RatingError
            If an item is missing, unknown, not an integer, or off the scale or its step.
        """
        from study.errors import RatingError

        keys = [item.key for item in self.items]
        unknown = sorted(set(ratings) - set(keys))
        if unknown:
            raise RatingError(f"unknown questionnaire item(s) {unknown!r}: expected items {keys}")
        lo, hi = self.scale
        expected = f"an integer {lo}..{hi}" + (f" in steps of {self.step}" if self.step > 1 else "")
        out: dict[str, int] = {}
        for k in keys:
            if k not in ratings:
                raise RatingError(f"rating for {k!r} is missing: expected {expected}")
            value = ratings[k]
            if (
                isinstance(value, bool)
                or not isinstance(value, int)
                or not lo <= value <= hi
                or (value - lo) % self.step
            ):
                raise RatingError(f"rating {k}={value!r} is out of range: expected {expected}")
            out[k] = int(value)
        return out


_RESERVED = ("participant_id", "order_index", "condition_order", "simulated", "status", "withdrawn_wall")


def _field_key() -> Check:
    expected = f"a snake_case identifier other than {list(_RESERVED)}"
    return Check(expected, lambda v, ctx, where: v if isinstance(v, str) and v.isidentifier() and v not in _RESERVED
                 else _raise(expected))


def _levels() -> Check:
    expected = "a list of non-empty strings (empty list: free text)"

    def run(value: Any, ctx: Context, where: str) -> tuple[str, ...]:
        if not isinstance(value, list) or not all(isinstance(v, str) and v.strip() for v in value):
            raise Invalid(expected)
        return tuple(value)

    return Check(expected, run)


@dataclass(frozen=True, slots=True)
class ParticipantField(Table):
    """One field recorded about each participant at registration (``[participants].fields``).

    ``levels`` are the allowed answers (empty: any one-line text); ``"n/a"``
    (not given, or declined) is always allowed.
    """

    key: str = toml_key(_field_key())
    description: str = toml_key(string())
    levels: tuple[str, ...] = toml_key(_levels(), ())

    def check(self, value: str) -> str:
        """The value, stripped, if it is allowed; else a ParticipantError naming both."""
        from study.errors import ParticipantError

        text = str(value).strip()
        if text == "n/a" or text in self.levels or (text and not self.levels and "\t" not in text and "\n" not in text):
            return text
        expected = f"one of {list(self.levels) + ['n/a']}" if self.levels else "one line of text, or n/a"
        raise ParticipantError(f"participant field {self.key} = {value!r}: expected {expected}")


@dataclass(frozen=True, slots=True, kw_only=True)
class ParticipantsSpec(Table):
    """``[participants]`` (optional): the fields asked at registration (``participants.tsv`` columns)."""

    fields: tuple[ParticipantField, ...] = toml_key(
        tables(ParticipantField, what="{key, description, levels} tables"), ()
    )

    def cross_checks(self) -> Iterator[tuple[str, Any, str]]:
        keys = [f.key for f in self.fields]
        if len(set(keys)) != len(keys):
            yield "fields", keys, "distinct keys"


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
            yield (
                "odometry_startup_s",
                self.odometry_startup_s,
                f"at least odometry_timeout_s ({self.odometry_timeout_s:g} s)",
            )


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
    "participants": ParticipantsSpec,
}
OPTIONAL_TABLES = ("participants",)
"""Tables a protocol may leave out (every key has a default)."""
