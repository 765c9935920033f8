"""Load and validate a study protocol file (``protocols/*.toml``) once; fail closed.

:func:`load_protocol` parses the TOML, checks every table and returns a frozen
:class:`Protocol`; any problem raises :class:`~study.errors.ProtocolError`
naming the file, the table, the key and what was expected (its ``problems``
lists them all). :func:`inspect_protocol` does the same without raising and
also returns every resolved value, defaults marked (``tacnav protocol check``).

Who checks which table:

- the study layer's own tables (``[study]``, ``[calibration]``, ``[task]``,
  ``[questionnaire]``, ``[safety]``, ``[room]``) are the dataclasses below,
  read declaratively (:mod:`study.protocol_schema`: one field per key);
- each ``[conditions.<name>]`` is read by its controller's config dataclass in
  the device layer (``TactileConfig.from_mapping`` and friends), so a key is
  allowed exactly when that config has a field of its name;
- ``[robot]`` by :class:`~interfaces.stretch.kinematics.BaseParams`;
- the rules across tables (speeds within ``[robot]``, ``[robot]`` within the
  Stretch 3's own limits, watchdog and republish timing) by
  :mod:`study.protocol_rules`.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any

from interfaces.compat import tomllib
from interfaces.config_table import did_you_mean
from interfaces.stretch.kinematics import BaseParams
from study.controllers import CONTROLLERS, ConfigType, controller_kind
from study.errors import ProtocolError
from study.protocol_schema import Context, Resolved, resolve
from study.protocol_tables import (
    OPTIONAL_TABLES,
    QUESTIONNAIRE_CONTROLS,
    QUESTIONNAIRE_TIMINGS,
    SPLITS,
    TABLES,
    TLX_SUBSCALES,
    CalibrationSpec,
    ParticipantField,
    ParticipantsSpec,
    QuestionnaireItem,
    QuestionnaireSpec,
    RoomSpec,
    SafetySpec,
    StudySpec,
    TaskSpec,
)

__all__ = [
    "CONTROLLERS",
    "QUESTIONNAIRE_CONTROLS",
    "QUESTIONNAIRE_TIMINGS",
    "SPLITS",
    "TABLES",
    "TLX_SUBSCALES",
    "CalibrationSpec",
    "ParticipantField",
    "ParticipantsSpec",
    "Protocol",
    "ProtocolReport",
    "QuestionnaireItem",
    "QuestionnaireSpec",
    "RoomSpec",
    "SafetySpec",
    "StudySpec",
    "TaskSpec",
    "DEFAULT_PROTOCOL",
    "PROTOCOLS_DIR",
    "inspect_protocol",
    "load_protocol",
]

_OTHER_TABLES = ("conditions", "robot")

#: The protocols that ship with the package (``protocols/`` of a clone; package data of an install).
PROTOCOLS_DIR = Path(__file__).resolve().parent / "protocols"
#: The pilot study's protocol: the default of ``tacnav demo``.
DEFAULT_PROTOCOL = PROTOCOLS_DIR / "pilot.toml"


# -- the protocol ------------------------------------------------------------------------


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
    robot : BaseParams
        ``[robot]``: the base's limits and rates.
    """

    path: Path
    sha256: str
    raw: Mapping[str, Any]
    study: StudySpec
    calibration: CalibrationSpec
    task: TaskSpec
    questionnaire: QuestionnaireSpec
    safety: SafetySpec
    room: RoomSpec
    robot: BaseParams
    participants: ParticipantsSpec

    @property
    def participant_fields(self) -> tuple[ParticipantField, ...]:
        """``[participants].fields``: what is recorded about each participant at registration."""
        return self.participants.fields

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
        table: Mapping[str, Any] = self.raw["conditions"][name]
        return table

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
        try:
            return _controller_class(table["controller"]).from_mapping(table)
        except (ValueError, TypeError, KeyError) as exc:
            raise ProtocolError(f"{self.path}: [conditions.{condition}]: {exc}") from exc


@dataclass(frozen=True)
class ProtocolReport:
    """What :func:`inspect_protocol` found: the protocol (None on any problem), values, problems.

    Attributes
    ----------
    path : Path
    protocol : Protocol or None
    resolved : list of Resolved
        Every value in force, table by table, ``default`` True where the file
        does not set it.
    problems : list of str
        One line each, naming the file, the table and the key.
    """

    path: Path
    protocol: Protocol | None
    resolved: list[Resolved]
    problems: list[str]

    @property
    def ok(self) -> bool:
        return not self.problems


def _controller_class(name: str) -> ConfigType:
    return controller_kind(name).config()


def _read(path: Path, ctx: Context) -> tuple[bytes, dict[str, Any]] | None:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ProtocolError(f"protocol file {str(path)!r} cannot be read: {exc.strerror}") from exc
    try:
        return data, tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        ctx.problem(f"not a valid TOML file: {exc}")
        return None


def _conditions(raw: Mapping[str, Any], names: tuple[str, ...], ctx: Context, check: bool) -> dict[str, Any]:
    """Each ``[conditions.<name>]`` through its controller's config dataclass; name -> config."""
    table = raw.get("conditions")
    if not isinstance(table, Mapping):
        ctx.problem(f"[conditions] is {table!r}: expected a [conditions.<name>] table per condition")
        return {}
    configs: dict[str, Any] = {}
    for name in names:
        where = f"conditions.{name}"
        cond = table.get(name)
        if cond is None:
            ctx.problem(f"[study].conditions names {name!r} but [{where}] is missing")
            continue
        if not isinstance(cond, Mapping):
            ctx.problem(f"[{where}] is {cond!r}: expected a table")
            continue
        kind = cond.get("controller")
        if kind not in CONTROLLERS:
            expected = f"one of {list(CONTROLLERS)}{did_you_mean(str(kind), CONTROLLERS)}"
            ctx.bad_value(where, "controller", kind, expected)
            continue
        missing = [k for k in ("max_linear", "max_angular") if k not in cond]
        for k in missing:
            ctx.problem(f"[{where}] is missing key {k!r} (expected the condition's speed limit, a number > 0)")
        if missing or not check:
            continue
        try:
            config = _controller_class(kind).from_mapping(cond)
        except ImportError:
            continue  # that controller is not installed here; reported when used
        except (ValueError, TypeError) as exc:
            ctx.problem(f"[{where}]: {exc}")
            continue
        configs[name] = config
        ctx.resolved += [Resolved(where, f.name, getattr(config, f.name), f.name not in cond) for f in fields(config)]
    for extra in sorted(set(table) - set(names)):
        ctx.problem(f"[conditions.{extra}] is not in [study].conditions {list(names)}{did_you_mean(extra, names)}")
    return configs


def _robot(raw: Mapping[str, Any], ctx: Context) -> BaseParams | None:
    table = raw.get("robot")
    if not isinstance(table, Mapping):
        ctx.problem(f"[robot] is {table!r}: expected a table (the base's limits)")
        return None
    try:
        params = BaseParams.from_mapping(raw)
    except ValueError as exc:
        ctx.problem(str(exc) if str(exc).startswith("[robot]") else f"[robot]: {exc}")
        return None
    ctx.resolved += [Resolved("robot", f.name, getattr(params, f.name), f.name not in table) for f in fields(params)]
    return params


def _with_tactile_model(calibration: CalibrationSpec | None, configs: Mapping[str, Any]) -> CalibrationSpec | None:
    """The calibration spec with the tactile decoder's model filled in (what the calibration must train)."""
    from interfaces.tactile.config import TactileConfig

    models = {c.model for c in configs.values() if isinstance(c, TactileConfig)}
    if calibration is None or not models:
        return calibration
    return dataclasses.replace(calibration, tactile_model=models.pop()) if len(models) == 1 else calibration


def inspect_protocol(path: str | Path, *, check_controllers: bool = True) -> ProtocolReport:
    """Read and check a protocol file; collect every problem and every resolved value.

    Raises
    ------
    ProtocolError
        Only when the file cannot be read at all.
    """
    from study.protocol_rules import check_across_tables

    file = Path(path)
    ctx = Context(file)
    read = _read(file, ctx)
    if read is None:
        return ProtocolReport(file, None, ctx.resolved, ctx.problems)
    data, raw = read
    for name in sorted(set(raw) - set(TABLES) - set(_OTHER_TABLES)):
        ctx.unknown_key("", name, [*TABLES, *_OTHER_TABLES])
    specs: dict[str, Any] = {}
    for name, cls in TABLES.items():
        if name not in raw and name not in OPTIONAL_TABLES:
            ctx.problem(f"[{name}] is missing (expected a [{name}] table)")
            continue
        specs[name] = resolve(cls, raw.get(name, {}), name, ctx)
    study: StudySpec | None = specs.get("study")
    configs = _conditions(raw, study.conditions, ctx, check_controllers) if study is not None else {}
    robot = _robot(raw, ctx)
    check_across_tables(raw, specs, robot, configs if check_controllers else None, ctx)
    specs["calibration"] = _with_tactile_model(specs.get("calibration"), configs)
    protocol = None
    if not ctx.problems and robot is not None and all(specs.get(n) is not None for n in TABLES):
        protocol = Protocol(
            path=file,
            sha256=hashlib.sha256(data).hexdigest(),
            raw=MappingProxyType(raw),
            robot=robot,
            **specs,
        )
    return ProtocolReport(file, protocol, ctx.resolved, ctx.problems)


def load_protocol(path: str | Path, *, check_controllers: bool = True) -> Protocol:
    """Read, parse and validate a protocol file; refuse it on any problem.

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
        Naming the file, the table, the key and what was expected; its
        ``problems`` holds every problem found (``tacnav protocol check`` lists them).
    """
    report = inspect_protocol(path, check_controllers=check_controllers)
    if report.protocol is None:
        problems = report.problems or [f"{report.path}: not a usable protocol"]
        more = len(problems) - 1
        message = problems[0] + (f" (and {more} more: run tacnav protocol check {report.path})" if more else "")
        raise ProtocolError(message, problems=problems)
    return report.protocol
