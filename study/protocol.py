"""Load and validate a study protocol file (``protocols/*.toml``) once.

:func:`load_protocol` parses the TOML, checks every section the study layer
uses, and returns a frozen :class:`Protocol`. An error names the file, the key
and what was expected. The controller sections are mapped to the device
layer's config dataclasses (``TactileConfig.from_mapping`` and friends) by
:meth:`Protocol.controller_config`.
"""

from __future__ import annotations

import hashlib
import importlib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from interfaces.types import Intent
from study.errors import ProtocolError

__all__ = [
    "CONTROLLERS",
    "CalibrationSpec",
    "ParticipantField",
    "Protocol",
    "QuestionnaireItem",
    "QuestionnaireSpec",
    "StudySpec",
    "TaskSpec",
    "load_protocol",
]

#: controller name -> (module, config class) in the device layer.
CONTROLLERS: dict[str, tuple[str, str]] = {
    "tactile": ("interfaces.tactile.controller", "TactileConfig"),
    "joystick": ("interfaces.joystick", "JoystickConfig"),
    "voice": ("interfaces.voice", "VoiceConfig"),
}
_PHASES = ("start", "reached_table", "picked_bottle", "returned")
SPLITS = ("paper", "nested-cv")
"""``[calibration].split``: the paper's 80/20 split, or nested cross-validation on all windows."""
QUESTIONNAIRE_CONTROLS = ("buttons", "slider")
QUESTIONNAIRE_TIMINGS = ("after_all", "after_each")
TLX_SUBSCALES = ("mental", "physical", "temporal", "performance", "effort", "frustration")
"""The NASA-TLX subscales' keys (the default of ``[questionnaire].tlx_items``)."""


class _Section:
    """Typed getters over one TOML table; errors name file, key and expectation."""

    def __init__(self, file: Path, name: str, table: Any) -> None:
        self.file, self.name = file, name
        if not isinstance(table, Mapping):
            raise ProtocolError(f"{file}: [{name}] is {table!r}: expected a table")
        self.table = table

    def fail(self, key: str, value: Any, expected: str) -> ProtocolError:
        return ProtocolError(f"{self.file}: [{self.name}].{key} = {value!r}: expected {expected}")

    def get(self, key: str, expected: str, default: Any = ...) -> Any:
        if key not in self.table:
            if default is not ...:
                return default
            raise ProtocolError(f"{self.file}: [{self.name}] is missing key {key!r} (expected {expected})")
        return self.table[key]

    def number(self, key: str, *, minimum: float = 0.0, strict: bool = True, default: Any = ...) -> float:
        what = f"a number {'>' if strict else '>='} {minimum:g}"
        value = self.get(key, what, default)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise self.fail(key, value, what)
        if value < minimum or (strict and value == minimum):
            raise self.fail(key, value, what)
        return float(value)

    def integer(self, key: str, *, minimum: int = 1, default: Any = ...) -> int:
        what = f"an integer >= {minimum}"
        value = self.get(key, what, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.fail(key, value, what)
        return value

    def string(self, key: str, *, choices: tuple[str, ...] | None = None, default: Any = ...) -> str:
        what = f"one of {list(choices)}" if choices else "a non-empty string"
        value = self.get(key, what, default)
        if not isinstance(value, str) or not value or (choices and value not in choices):
            raise self.fail(key, value, what)
        return value

    def strings(self, key: str, *, choices: tuple[str, ...] | None = None, unique: bool = True) -> tuple[str, ...]:
        what = "a list of distinct strings" + (f" from {list(choices)}" if choices else "")
        value = self.get(key, what)
        if (
            not isinstance(value, list)
            or not value
            or not all(isinstance(v, str) and v for v in value)
            or (choices and not set(value) <= set(choices))
            or (unique and len(set(value)) != len(value))
        ):
            raise self.fail(key, value, what)
        return tuple(value)

    def points(self, key: str, *, default: Any = ...) -> tuple[tuple[float, float], ...]:
        what = "a list of [x, y] pairs of numbers, m"
        value = self.get(key, what, default)
        ok = isinstance(value, list) and all(
            isinstance(p, list)
            and len(p) == 2
            and all(isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c) for c in p)
            for p in value
        )
        if not ok:
            raise self.fail(key, value, what)
        return tuple((float(p[0]), float(p[1])) for p in value)

    def sub(self, key: str) -> _Section:
        return _Section(self.file, f"{self.name}.{key}", self.get(key, "a table"))


@dataclass(frozen=True, slots=True)
class StudySpec:
    """``[study]``: name, the conditions and how they are ordered."""

    name: str
    description: str
    conditions: tuple[str, ...]
    counterbalancing: str
    control_rate_hz: float


@dataclass(frozen=True, slots=True)
class CalibrationSpec:
    """``[calibration]``: what is prompted and captured before the conditions.

    ``window_samples`` (= round(window_s * sample_rate_hz), 45 in the pilot) is
    the resampled length of every window the classifier is trained on.
    ``split`` is how the accuracy shown at calibration is measured and what
    the session uses: ``"paper"`` (Section III-B: shuffle, train on 80 % of
    the windows, 160 of 200, report the accuracy on the other 40; the model
    trained on the 160 drives the trial) or ``"nested-cv"`` (train on all
    windows; the accuracy is ``cv_folds``-fold cross-validation of the whole
    training, search included).
    """

    intents: tuple[Intent, ...]
    samples_per_intent: int
    window_s: float
    sample_rate_hz: float
    countdown_s: float
    rest_between_samples_s: float
    method: str
    cv_folds: int
    split: str = "paper"

    @property
    def window_samples(self) -> int:
        return round(self.window_s * self.sample_rate_hz)

    @property
    def n_windows(self) -> int:
        return self.samples_per_intent * len(self.intents)


@dataclass(frozen=True, slots=True)
class TaskSpec:
    """``[task]``: the navigation task's phases, timeout and route (m)."""

    phases: tuple[str, ...]
    timeout_s: float
    pickup_s: float
    route_out: tuple[tuple[float, float], ...]
    route_back: tuple[tuple[float, float], ...]
    waypoint_radius: float
    phase_keys: Mapping[str, str]


@dataclass(frozen=True, slots=True)
class QuestionnaireItem:
    """One rating item: ``key`` in the data, ``label`` in plots, ``text`` shown.

    ``anchors`` are the words at the ends of this item's scale (None: the
    questionnaire's); ``definition`` is the longer explanation shown under the
    question (the TLX rating scale definitions).
    """

    key: str
    label: str
    text: str
    inverted: bool
    anchors: tuple[str, str] | None = None
    definition: str = ""


@dataclass(frozen=True, slots=True)
class QuestionnaireSpec:
    """``[questionnaire]``: the items, the scale (inclusive) and the wording."""

    scale: tuple[int, int]
    items: tuple[QuestionnaireItem, ...]
    instructions: str
    anchors: tuple[str, str]
    step: int = 1
    control: str = "buttons"
    when: str = "after_all"
    tlx_items: tuple[str, ...] = ()
    pairwise_weights: bool = False

    @property
    def tlx_subscales(self) -> tuple[QuestionnaireItem, ...]:
        """The items that are NASA-TLX subscales (``tlx_items``), in item order."""
        return tuple(item for item in self.items if item.key in self.tlx_items)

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
        expected = f"an integer {lo}..{hi}" + (f" in steps of {self.step}" if self.step > 1 else "")
        out: dict[str, int] = {}
        for key in keys:
            if key not in ratings:
                raise RatingError(f"rating for {key!r} is missing: expected {expected}")
            value = ratings[key]
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi or (value - lo) % self.step:
                raise RatingError(f"rating {key}={value!r} is out of range: expected {expected}")
            out[key] = int(value)
        return out


@dataclass(frozen=True, slots=True)
class ParticipantField:
    """One field recorded about each participant at registration (``[participants].fields``).

    ``levels`` are the allowed answers (empty: any one-line text); ``"n/a"``
    (not given, or declined) is always allowed.
    """

    key: str
    description: str
    levels: tuple[str, ...] = ()

    def check(self, value: str) -> str:
        """The value, stripped, if it is allowed; else a ParticipantError naming both."""
        from study.errors import ParticipantError

        text = str(value).strip()
        if text == "n/a" or (text and not self.levels and "\t" not in text and "\n" not in text):
            return text
        if text in self.levels:
            return text
        expected = f"one of {list(self.levels) + ['n/a']}" if self.levels else "one line of text, or n/a"
        raise ParticipantError(f"participant field {self.key} = {value!r}: expected {expected}")


@dataclass(frozen=True, slots=True)
class Protocol:
    """A validated protocol file.

    Attributes
    ----------
    path : Path
        The file it was read from.
    sha256 : str
        Hex digest of the file's bytes (recorded with every study).
    raw : Mapping
        The whole parsed TOML, read-only (other layers' sections as written).
    """

    path: Path
    sha256: str
    raw: Mapping[str, Any]
    study: StudySpec
    calibration: CalibrationSpec
    task: TaskSpec
    questionnaire: QuestionnaireSpec
    participant_fields: tuple[ParticipantField, ...] = ()

    def section(self, name: str) -> Mapping[str, Any]:
        """A top-level table (``"room"``, ``"robot"``, ``"safety"``) as a mapping."""
        table = self.raw.get(name)
        if not isinstance(table, Mapping):
            raise ProtocolError(f"{self.path}: [{name}] is missing (expected a table)")
        return table

    def condition(self, name: str) -> Mapping[str, Any]:
        """The ``[conditions.<name>]`` table."""
        if name not in self.study.conditions:
            raise ProtocolError(f"{self.path}: condition {name!r} is not one of {list(self.study.conditions)}")
        return self.raw["conditions"][name]

    def controller_config(self, condition: str) -> Any:
        """The device layer's config dataclass for ``condition`` (``XConfig.from_mapping``).

        Raises
        ------
        ProtocolError
            If the section does not fit the controller's config.
        ImportError
            If the controller's module is not available.
        """
        table = self.condition(condition)
        module_name, class_name = CONTROLLERS[table["controller"]]
        cls = getattr(importlib.import_module(module_name), class_name, None)
        if cls is None:
            raise ImportError(f"{module_name}.{class_name} is not available: cannot configure {condition!r}")
        try:
            return cls.from_mapping(table)
        except (ValueError, TypeError, KeyError) as exc:
            raise ProtocolError(f"{self.path}: [conditions.{condition}]: {exc}") from exc


def _file_digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def load_protocol(path: str | Path, *, check_controllers: bool = True) -> Protocol:
    """Read, parse and validate a protocol file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    check_controllers : bool
        Also map each condition to its controller's config dataclass, so a bad
        controller parameter is reported now rather than mid-session (skipped
        for a controller whose module is not installed).

    Raises
    ------
    ProtocolError
        Naming the file, the key and what was expected.
    """
    file = Path(path)
    try:
        data = file.read_bytes()
    except OSError as exc:
        raise ProtocolError(f"protocol file {str(file)!r} cannot be read: {exc.strerror}") from exc
    try:
        raw = tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ProtocolError(f"{file}: not a valid TOML file: {exc}") from exc
    top = _Section(file, "", raw)

    st = _Section(file, "study", top.get("study", "a [study] table"))
    study = StudySpec(
        name=st.string("name"),
        description=st.string("description", default=""),
        conditions=st.strings("conditions", choices=None),
        counterbalancing=st.string("counterbalancing", choices=("balanced-latin-square",)),
        control_rate_hz=st.number("control_rate_hz"),
    )
    conds = _Section(file, "conditions", top.get("conditions", "a [conditions.<name>] table per condition"))
    for name in study.conditions:
        if name not in conds.table:
            raise ProtocolError(
                f"{file}: [study].conditions names {name!r} but [conditions.{name}] is missing"
            )
        cs = conds.sub(name)
        cs.string("controller", choices=tuple(CONTROLLERS))
        cs.number("max_linear")
        cs.number("max_angular")

    ca = _Section(file, "calibration", top.get("calibration", "a [calibration] table"))
    intent_names = ca.strings("intents", choices=tuple(i.value for i in Intent))
    if len(intent_names) != len(Intent):
        raise ca.fail("intents", list(intent_names), f"all five intents {[i.value for i in Intent]}")
    calibration = CalibrationSpec(
        intents=tuple(Intent(n) for n in intent_names),
        samples_per_intent=ca.integer("samples_per_intent", minimum=2),
        window_s=ca.number("window_s"),
        sample_rate_hz=ca.number("sample_rate_hz"),
        countdown_s=ca.number("countdown_s", strict=False),
        rest_between_samples_s=ca.number("rest_between_samples_s", strict=False),
        method=ca.string("method"),
        cv_folds=ca.integer("cv_folds", minimum=2, default=5),
        split=ca.string("split", choices=SPLITS, default="paper"),
    )
    if calibration.cv_folds > calibration.samples_per_intent:
        raise ca.fail("cv_folds", calibration.cv_folds, f"at most samples_per_intent ({calibration.samples_per_intent})")
    if calibration.split == "paper" and calibration.samples_per_intent < 5:
        raise ca.fail("samples_per_intent", calibration.samples_per_intent,
                      "at least 5 with split = 'paper' (one test window per intent in the 20 %)")

    ta = _Section(file, "task", top.get("task", "a [task] table"))
    phases = ta.strings("phases", choices=_PHASES)
    if phases != _PHASES:
        raise ta.fail("phases", list(phases), f"exactly {list(_PHASES)}")
    keys = ta.get("phase_keys", "a table phase -> key", {})
    pk = _Section(file, "task.phase_keys", keys)
    phase_keys = {p: pk.string(p) for p in pk.table}
    bad = sorted(set(phase_keys) - set(phases))
    if bad or any(len(k) != 1 or k == " " for k in phase_keys.values()):
        raise ta.fail("phase_keys", keys, "a table phase -> one key (not SPACE) for phases of [task].phases")
    task = TaskSpec(
        phases=phases,
        timeout_s=ta.number("timeout_s"),
        pickup_s=ta.number("pickup_s", strict=False, default=0.0),
        route_out=ta.points("route_out", default=[]),
        route_back=ta.points("route_back", default=[]),
        waypoint_radius=ta.number("waypoint_radius", default=0.3),
        phase_keys=MappingProxyType(phase_keys),
    )

    questionnaire = _questionnaire(_Section(file, "questionnaire", top.get("questionnaire", "a [questionnaire] table")))
    participant_fields = _participant_fields(file, top.get("participants", "a [participants] table", {}))
    for name in ("room", "robot", "safety"):
        _Section(file, name, top.get(name, f"a [{name}] table"))

    protocol = Protocol(
        path=file,
        sha256=_file_digest(data),
        raw=MappingProxyType(raw),
        study=study,
        calibration=calibration,
        task=task,
        questionnaire=questionnaire,
        participant_fields=participant_fields,
    )
    if check_controllers:
        for name in study.conditions:
            try:
                protocol.controller_config(name)
            except ImportError:
                continue  # that controller is not installed here; reported when used
    return protocol


def _anchors(section: _Section, default: Any) -> tuple[str, str] | None:
    value = section.get("anchors", "two strings", default)
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 2 or not all(isinstance(a, str) and a for a in value):
        raise section.fail("anchors", value, "two strings [low end, high end]")
    return (value[0], value[1])


def _questionnaire(qu: _Section) -> QuestionnaireSpec:
    """``[questionnaire]``: the scale and its step, the items, the wording, when and how it is asked."""
    scale = qu.get("scale", "[low, high] integers")
    if (
        not isinstance(scale, list)
        or len(scale) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in scale)
        or scale[0] >= scale[1]
    ):
        raise qu.fail("scale", scale, "[low, high] integers with low < high")
    step = qu.integer("step", minimum=1, default=1)
    if (scale[1] - scale[0]) % step:
        raise qu.fail("step", step, f"a step dividing high - low = {scale[1] - scale[0]}")
    raw_items = qu.get("items", "a list of {key, label, text, inverted} tables")
    if not isinstance(raw_items, list) or not raw_items:
        raise qu.fail("items", raw_items, "a non-empty list of {key, label, text, inverted} tables")
    items = []
    for i, entry in enumerate(raw_items):
        it = _Section(qu.file, f"questionnaire.items[{i}]", entry)
        inverted = it.get("inverted", "true or false")
        if not isinstance(inverted, bool):
            raise it.fail("inverted", inverted, "true or false")
        key = it.string("key")
        if not key.isidentifier():
            raise it.fail("key", key, "a snake_case identifier")
        definition = it.get("definition", "a string", "")
        if not isinstance(definition, str):
            raise it.fail("definition", definition, "a string")
        items.append(QuestionnaireItem(key, it.string("label"), it.string("text"), inverted,
                                       anchors=_anchors(it, None), definition=definition))
    keys = [item.key for item in items]
    if len(set(keys)) != len(items):
        raise qu.fail("items", keys, "distinct keys")
    default_tlx = [k for k in keys if k in TLX_SUBSCALES]
    tlx_items = qu.get("tlx_items", "a list of item keys", default_tlx)
    if not isinstance(tlx_items, list) or not set(tlx_items) <= set(keys) or len(set(tlx_items)) != len(tlx_items):
        raise qu.fail("tlx_items", tlx_items, f"a list of distinct item keys from {keys}")
    pairwise = qu.get("pairwise_weights", "true or false", False)
    if not isinstance(pairwise, bool):
        raise qu.fail("pairwise_weights", pairwise, "true or false")
    if pairwise and len(tlx_items) < 2:
        raise qu.fail("pairwise_weights", pairwise, "false unless tlx_items names two or more items")
    return QuestionnaireSpec(
        scale=(scale[0], scale[1]),
        items=tuple(items),
        instructions=qu.string("instructions", default="Please rate the control method you just used."),
        anchors=_anchors(qu, ["Very low", "Very high"]) or ("Very low", "Very high"),
        step=step,
        control=qu.string("control", choices=QUESTIONNAIRE_CONTROLS, default="buttons"),
        when=qu.string("when", choices=QUESTIONNAIRE_TIMINGS, default="after_all"),
        tlx_items=tuple(k for k in keys if k in tlx_items),
        pairwise_weights=pairwise,
    )


def _participant_fields(file: Path, table: Any) -> tuple[ParticipantField, ...]:
    """``[participants].fields``: what is recorded about each participant at registration."""
    section = _Section(file, "participants", table)
    raw = section.get("fields", "a list of {key, description, levels} tables", [])
    if not isinstance(raw, list):
        raise section.fail("fields", raw, "a list of {key, description, levels} tables")
    fields = []
    reserved = ("participant_id", "order_index", "condition_order", "simulated", "status", "withdrawn_wall")
    for i, entry in enumerate(raw):
        f = _Section(file, f"participants.fields[{i}]", entry)
        key = f.string("key")
        if not key.isidentifier() or key in reserved:
            raise f.fail("key", key, f"a snake_case identifier other than {list(reserved)}")
        levels = f.get("levels", "a list of strings", [])
        if not isinstance(levels, list) or not all(isinstance(v, str) and v.strip() for v in levels):
            raise f.fail("levels", levels, "a list of non-empty strings (empty list: free text)")
        fields.append(ParticipantField(key, f.string("description"), tuple(levels)))
    if len({f.key for f in fields}) != len(fields):
        raise section.fail("fields", [f.key for f in fields], "distinct keys")
    return tuple(fields)
