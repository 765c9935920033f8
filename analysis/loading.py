"""Read a study folder as written by ``study/`` (see ``docs/data-format.md``).

Everything the analysis knows comes through :func:`load_study`. It checks what
it reads and raises :class:`StudyDataError` naming the file and the bad value.
ROS 2 bags are read on demand by :func:`analysis.bags.read_bag`.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from interfaces.compat import tomllib

__all__ = [
    "ConditionRun",
    "Study",
    "StudyDataError",
    "load_study",
    "read_events",
]

log = logging.getLogger(__name__)

PARTICIPANT_COLUMNS = ("participant_id", "order_index", "condition_order", "simulated")
RATING_COLUMNS = ("participant_id", "condition", "item", "value", "simulated")
PAIR_COLUMNS = ("participant_id", "condition", "position", "first", "second", "chosen", "simulated")
# "t_wall" (epoch s) came later: a folder from before has none, so it is not required.
TRAJECTORY_COLUMNS = ("t", "x", "y", "yaw", "linear", "angular", "cmd_linear", "cmd_angular", "intent", "phase")
_PARTICIPANT_ID = re.compile(r"^sub-[A-Za-z0-9]+$")


class StudyDataError(ValueError):
    """A file of the study folder is missing, malformed or inconsistent."""


@dataclass(frozen=True)
class ConditionRun:
    """One participant's run of one condition (``sub-<ID>/cond-<c>/``).

    Attributes
    ----------
    participant_id, condition : str
        As in ``participants.tsv`` and the protocol.
    folder : Path
        The condition folder.
    events : list of dict
        The condition's event log, in file order.
    trajectory : DataFrame or None
        The tidy trajectory table, or None when the file is missing.
    bag : Path or None
        The bag folder, or None when it is missing.
    """

    participant_id: str
    condition: str
    folder: Path
    events: list[dict[str, Any]]
    trajectory: pd.DataFrame | None
    bag: Path | None

    @property
    def finished(self) -> bool:
        """True when the last event is ``trial_end`` (the run is complete on disk)."""
        return bool(self.events) and self.events[-1].get("kind") == "trial_end"

    @property
    def end_reason(self) -> str | None:
        """The ``reason`` of the final ``trial_end``, or None if unfinished."""
        return str(self.events[-1].get("reason")) if self.finished else None


@dataclass(frozen=True)
class Study:
    """Everything read from one study folder.

    Attributes
    ----------
    root : Path
        The study folder.
    description : dict
        ``dataset_description.json``.
    protocol : dict
        The parsed ``protocol.toml`` copy.
    protocol_sha256 : str
        sha256 of the ``protocol.toml`` bytes, computed here.
    participants : DataFrame
        ``participants.tsv`` (``simulated`` as bool; ``status`` "active" when
        the file has no such column), the participants analysed: withdrawn
        ones are left out unless ``include_withdrawn``.
    ratings : DataFrame
        All ratings, long: participant_id, condition, item, value (int, raw), simulated.
    tlx_pairs : DataFrame
        The NASA-TLX pairwise comparisons (``*_tlx-pairs.tsv``), one row per
        comparison: participant_id, condition, position, first, second,
        chosen, simulated; empty when the protocol asks for none.
    runs : list of ConditionRun
        One per condition folder found (unfinished ones included; see ``finished``).
    aborted : list of Path
        ``cond-<c>.aborted-<n>`` folders (restarted attempts, not analysed).
    notes : list of str
        Things the reader noticed and the report should show.
    interviews : dict of str to str
        Participant id -> the experimenter's interview notes (``sub-<ID>_interview.txt``).
    withdrawn : DataFrame
        The ``participants.tsv`` rows of withdrawn participants left out of
        the analysis (none with ``include_withdrawn``: they are in ``participants``).
    sessions : dict of str to dict
        Participant id -> ``session.json`` (state, restarts, provenance); absent ones are left out.
    session_events : dict of str to list of dict
        Participant id -> the session log (``sub-<ID>_events.jsonl``: state changes, resumes).
    """

    root: Path
    description: dict[str, Any]
    protocol: dict[str, Any]
    protocol_sha256: str
    participants: pd.DataFrame
    ratings: pd.DataFrame
    runs: list[ConditionRun]
    tlx_pairs: pd.DataFrame = field(default_factory=lambda: _empty(PAIR_COLUMNS))
    aborted: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    interviews: dict[str, str] = field(default_factory=dict)
    withdrawn: pd.DataFrame = field(default_factory=lambda: _empty(PARTICIPANT_COLUMNS))
    sessions: dict[str, dict[str, Any]] = field(default_factory=dict)
    session_events: dict[str, list[dict[str, Any]]] = field(default_factory=dict)

    @property
    def simulated(self) -> bool:
        """True when any summary in the folder says the data is simulated."""
        flags = [bool(self.description.get("simulated", False))]
        flags += [bool(v) for v in self.participants["simulated"]]
        flags += [bool(v) for v in self.ratings["simulated"]]
        return any(flags)

    @property
    def dry_run_ids(self) -> list[str]:
        """Participants registered by a dry run (``tacnav session --dry-run``)."""
        return [pid for pid, dry in zip(self.participants["participant_id"], self.participants["dry_run"],
                                        strict=True) if dry]

    @property
    def recorded_sha256(self) -> str | None:
        """The protocol hash recorded in ``dataset_description.json``."""
        value = self.description.get("protocol_sha256")
        return None if value is None else str(value)

    @property
    def protocol_hash_matches(self) -> bool:
        """True when the recorded protocol hash equals that of ``protocol.toml``."""
        return self.recorded_sha256 is not None and self.recorded_sha256.lower() == self.protocol_sha256

    @property
    def conditions(self) -> list[str]:
        """The protocol's conditions, in protocol order."""
        return list(self.protocol["study"]["conditions"])

    @property
    def participant_ids(self) -> list[str]:
        """Participant ids in ``participants.tsv`` order."""
        return list(self.participants["participant_id"])

    def run(self, participant_id: str, condition: str) -> ConditionRun | None:
        """The run of ``participant_id`` in ``condition``, or None."""
        for r in self.runs:
            if r.participant_id == participant_id and r.condition == condition:
                return r
        return None


def load_study(root: Path | str, *, include_withdrawn: bool = False) -> Study:
    """Read and check a study folder.

    Parameters
    ----------
    root : path
        The study folder (holds ``dataset_description.json``).
    include_withdrawn : bool
        Analyse withdrawn participants too (``participants.tsv`` status
        ``withdrawn``); by default they are left out, and a note says so.

    Returns
    -------
    Study

    Raises
    ------
    StudyDataError
        A required file is missing or malformed; the message names the file.
    """
    root = Path(root)
    if not root.is_dir():
        raise StudyDataError(f"study folder {str(root)!r} does not exist or is not a folder")
    description = _read_json(root / "dataset_description.json")
    if not isinstance(description, dict):
        raise StudyDataError(f"{root / 'dataset_description.json'}: expected a JSON object, got {description!r}")
    protocol_path = root / "protocol.toml"
    try:
        protocol_bytes = protocol_path.read_bytes()
        protocol = tomllib.loads(protocol_bytes.decode("utf-8"))
    except FileNotFoundError as exc:
        raise StudyDataError(f"{protocol_path}: missing (the study must keep a copy of its protocol)") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise StudyDataError(f"{protocol_path}: not valid TOML: {exc}") from exc
    _check_protocol(protocol, protocol_path)
    conditions = list(protocol["study"]["conditions"])
    notes: list[str] = []

    participants = _read_participants(root / "participants.tsv", conditions)
    is_withdrawn = participants["status"] == "withdrawn"
    withdrawn = participants[is_withdrawn].reset_index(drop=True)
    for pid, when in zip(withdrawn["participant_id"], withdrawn["withdrawn_wall"], strict=True):
        notes.append(f"{pid} withdrew ({when}): " + ("analysed as asked (--include-withdrawn)" if include_withdrawn
                     else "left out of the analysis (their data is kept; --include-withdrawn analyses them)"))
    if not include_withdrawn:
        participants = participants[~is_withdrawn].reset_index(drop=True)
    runs: list[ConditionRun] = []
    aborted: list[Path] = []
    rating_frames: list[pd.DataFrame] = []
    pair_frames: list[pd.DataFrame] = []
    interviews: dict[str, str] = {}
    sessions: dict[str, dict[str, Any]] = {}
    session_events: dict[str, list[dict[str, Any]]] = {}
    for pid in participants["participant_id"]:
        sub = root / pid
        if not sub.is_dir():
            notes.append(f"{pid}: listed in participants.tsv but {sub.name}/ is missing")
            continue
        aborted += sorted(sub.glob("cond-*.aborted-*"))
        interview = sub / f"{pid}_interview.txt"
        if interview.is_file():
            interviews[pid] = interview.read_text(encoding="utf-8", errors="replace")
        _read_session(sub, pid, sessions, session_events, notes)
        for condition in conditions:
            folder = sub / f"cond-{condition}"
            if not folder.is_dir():
                notes.append(f"{pid}: no {folder.name}/ (condition not run)")
                continue
            run = _read_run(folder, pid, condition)
            if not run.finished:
                notes.append(f"{pid} {condition}: unfinished (last event is not trial_end); not analysed")
            runs.append(run)
            ratings_path = folder / f"{pid}_cond-{condition}_ratings.tsv"
            if ratings_path.exists():
                rating_frames.append(_read_ratings(ratings_path, pid, condition, protocol))
            elif run.finished:
                notes.append(f"{pid} {condition}: no ratings file {ratings_path.name}")
            pairs_path = folder / f"{pid}_cond-{condition}_tlx-pairs.tsv"
            if pairs_path.exists():
                pair_frames.append(_read_pairs(pairs_path, pid, condition, protocol))
    for path in aborted:
        notes.append(f"restarted attempt kept at {path.relative_to(root)} (not analysed)")
    ratings = pd.concat(rating_frames, ignore_index=True) if rating_frames else _empty(RATING_COLUMNS)
    tlx_pairs = pd.concat(pair_frames, ignore_index=True) if pair_frames else _empty(PAIR_COLUMNS)
    study = Study(
        root=root,
        description=description,
        protocol=protocol,
        protocol_sha256=hashlib.sha256(protocol_bytes).hexdigest(),
        participants=participants,
        ratings=ratings,
        runs=runs,
        tlx_pairs=tlx_pairs,
        aborted=aborted,
        notes=notes,
        interviews=interviews,
        withdrawn=withdrawn.iloc[0:0] if include_withdrawn else withdrawn,
        sessions=sessions,
        session_events=session_events,
    )
    if not study.protocol_hash_matches:
        notes.insert(
            0,
            f"protocol hash mismatch: dataset_description.json records {study.recorded_sha256!r}, "
            f"protocol.toml hashes to {study.protocol_sha256!r}",
        )
    log.info("loaded %s: %d participants, %d runs", root, len(participants), len(runs))
    return study


def read_events(path: Path) -> list[dict[str, Any]]:
    """Read an append-only JSONL event log.

    A torn last line (the writer was killed mid-line) is dropped with a
    warning; any other malformed line is an error.

    Raises
    ------
    StudyDataError
        A line is not a JSON object with ``t_mono`` (number) and ``kind``.
    """
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError as exc:
        raise StudyDataError(f"{path}: event log missing") from exc
    events: list[dict[str, Any]] = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            event = json.loads(line)
        except json.JSONDecodeError as exc:
            if number == len(lines):
                log.warning("%s: dropping torn last line %r", path, line[:60])
                break
            raise StudyDataError(f"{path}:{number}: not JSON: {line[:80]!r}") from exc
        if not isinstance(event, dict) or "kind" not in event or not _is_number(event.get("t_mono")):
            raise StudyDataError(f"{path}:{number}: expected an object with 't_mono' and 'kind', got {line[:80]!r}")
        events.append(event)
    return events


# --- helpers -----------------------------------------------------------------


def _empty(columns: Sequence[str]) -> pd.DataFrame:
    return pd.DataFrame({c: pd.Series(dtype=object) for c in columns})


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise StudyDataError(f"{path}: missing (is this a study folder?)") from exc
    except json.JSONDecodeError as exc:
        raise StudyDataError(f"{path}: not valid JSON: {exc}") from exc


def _read_tsv(path: Path, columns: Sequence[str]) -> pd.DataFrame:
    try:
        frame = pd.read_csv(path, sep="\t", dtype=str, keep_default_na=False)
    except FileNotFoundError as exc:
        raise StudyDataError(f"{path}: missing") from exc
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise StudyDataError(f"{path}: not a readable TSV: {exc}") from exc
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise StudyDataError(f"{path}: missing columns {missing!r}; has {list(frame.columns)!r}")
    return frame


def _parse_bool(value: str, path: Path) -> bool:
    text = str(value).strip().lower()
    if text in ("true", "1", "yes"):
        return True
    if text in ("false", "0", "no"):
        return False
    raise StudyDataError(f"{path}: simulated {value!r} is not true/false")


def _check_protocol(protocol: Mapping[str, Any], path: Path) -> None:
    try:
        conditions = protocol["study"]["conditions"]
        items = protocol["questionnaire"]["items"]
        low, high = protocol["questionnaire"]["scale"]
    except (KeyError, TypeError, ValueError) as exc:
        raise StudyDataError(
            f"{path}: needs [study].conditions and [questionnaire].scale/items; missing {exc}"
        ) from exc
    if not conditions or not all(isinstance(c, str) for c in conditions):
        raise StudyDataError(f"{path}: [study].conditions {conditions!r} is not a list of names")
    if not all(isinstance(i, dict) and "key" in i for i in items):
        raise StudyDataError(f"{path}: [questionnaire].items must be tables with a 'key'")
    if not (isinstance(low, int) and isinstance(high, int) and low < high):
        raise StudyDataError(f"{path}: [questionnaire].scale {[low, high]!r} is not [low, high] integers")


def _read_participants(path: Path, conditions: Sequence[str]) -> pd.DataFrame:
    frame = _read_tsv(path, PARTICIPANT_COLUMNS)
    for pid in frame["participant_id"]:
        if not _PARTICIPANT_ID.match(pid):
            raise StudyDataError(f"{path}: participant_id {pid!r} is not 'sub-<alphanumeric>'")
    duplicated = frame["participant_id"][frame["participant_id"].duplicated()].tolist()
    if duplicated:
        raise StudyDataError(f"{path}: participant ids listed twice: {duplicated!r}")
    for order in frame["condition_order"]:
        names = [c.strip() for c in order.split(",")]
        if sorted(names) != sorted(conditions):
            raise StudyDataError(f"{path}: condition_order {order!r} is not a permutation of {list(conditions)!r}")
    frame["simulated"] = [_parse_bool(v, path) for v in frame["simulated"]]
    # dry_run: since the dry-run marking; an older folder has no such column (no dry runs)
    frame["dry_run"] = [_parse_bool(v, path) for v in frame["dry_run"]] if "dry_run" in frame else False
    if "status" not in frame.columns:  # written before withdrawal existed
        frame["status"] = "active"
    if "withdrawn_wall" not in frame.columns:
        frame["withdrawn_wall"] = ""
    bad = sorted(set(frame["status"]) - {"active", "withdrawn"})
    if bad:
        raise StudyDataError(f"{path}: status {bad[0]!r} is not 'active' or 'withdrawn'")
    return frame


def _read_ratings(path: Path, pid: str, condition: str, protocol: Mapping[str, Any]) -> pd.DataFrame:
    frame = _read_tsv(path, RATING_COLUMNS)
    low, high = protocol["questionnaire"]["scale"]
    step = int(protocol["questionnaire"].get("step", 1))
    keys = {item["key"] for item in protocol["questionnaire"]["items"]}
    bad_ids = set(frame["participant_id"]) - {pid}
    if bad_ids:
        raise StudyDataError(f"{path}: participant_id {sorted(bad_ids)!r}, expected {pid!r}")
    bad_conditions = set(frame["condition"]) - {condition}
    if bad_conditions:
        raise StudyDataError(f"{path}: condition {sorted(bad_conditions)!r}, expected {condition!r}")
    unknown = set(frame["item"]) - keys
    if unknown:
        raise StudyDataError(f"{path}: item {sorted(unknown)!r} is not in the protocol's {sorted(keys)!r}")
    values = pd.to_numeric(frame["value"], errors="coerce")
    off_step = (values - low) % step != 0
    bad = frame["value"][values.isna() | (values % 1 != 0) | (values < low) | (values > high) | off_step].tolist()
    if bad:
        steps = f" in steps of {step}" if step > 1 else ""
        raise StudyDataError(f"{path}: value {bad[0]!r} is not an integer in {low}..{high}{steps}")
    if frame["item"].duplicated().any():
        raise StudyDataError(f"{path}: item {frame['item'][frame['item'].duplicated()].iloc[0]!r} rated twice")
    frame["value"] = values.astype(int)
    frame["simulated"] = [_parse_bool(v, path) for v in frame["simulated"]]
    return frame[list(RATING_COLUMNS)]


def _read_pairs(path: Path, pid: str, condition: str, protocol: Mapping[str, Any]) -> pd.DataFrame:
    frame = _read_tsv(path, PAIR_COLUMNS)
    keys = {item["key"] for item in protocol["questionnaire"]["items"]}
    if set(frame["participant_id"]) - {pid} or set(frame["condition"]) - {condition}:
        raise StudyDataError(f"{path}: rows for another participant or condition; expected {pid!r} {condition!r}")
    for column in ("first", "second", "chosen"):
        unknown = sorted(set(frame[column]) - keys)
        if unknown:
            raise StudyDataError(f"{path}: {column} {unknown[0]!r} is not an item of the protocol's {sorted(keys)!r}")
    bad = frame[(frame["chosen"] != frame["first"]) & (frame["chosen"] != frame["second"])]
    if len(bad):
        row = bad.iloc[0]
        raise StudyDataError(
            f"{path}: chosen {row['chosen']!r} is neither {row['first']!r} nor {row['second']!r} of its pair"
        )
    frame["position"] = pd.to_numeric(frame["position"], errors="coerce")
    if frame["position"].isna().any():
        raise StudyDataError(f"{path}: column 'position' has a missing or non-numeric value")
    frame["position"] = frame["position"].astype(int)
    frame["simulated"] = [_parse_bool(v, path) for v in frame["simulated"]]
    return frame[list(PAIR_COLUMNS)]


def _read_session(sub: Path, pid: str, sessions: dict[str, dict[str, Any]],
                  session_events: dict[str, list[dict[str, Any]]], notes: list[str]) -> None:
    """``session.json`` and the session log of one participant, where they exist (a bad one is a note)."""
    path = sub / "session.json"
    if path.is_file():
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            notes.append(f"{pid}: session.json is not readable JSON ({exc}); its records are not shown")
        else:
            if isinstance(data, dict):
                sessions[pid] = data
    log_path = sub / f"{pid}_events.jsonl"
    if log_path.is_file():
        session_events[pid] = read_events(log_path)


def _read_run(folder: Path, pid: str, condition: str) -> ConditionRun:
    stem = f"{pid}_cond-{condition}"
    events = read_events(folder / f"{stem}_events.jsonl")
    trajectory_path = folder / f"{stem}_trajectory.csv"
    trajectory: pd.DataFrame | None = None
    if trajectory_path.exists():
        try:
            trajectory = pd.read_csv(trajectory_path)
        except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
            raise StudyDataError(f"{trajectory_path}: not a readable CSV: {exc}") from exc
        missing = [c for c in TRAJECTORY_COLUMNS if c not in trajectory.columns]
        if missing:
            raise StudyDataError(f"{trajectory_path}: missing columns {missing!r}")
        t = pd.to_numeric(trajectory["t"], errors="coerce").to_numpy(dtype=float)
        if not np.isfinite(t).all():
            raise StudyDataError(f"{trajectory_path}: column 't' has a missing or non-numeric value")
    bag = folder / f"{stem}_bag"
    return ConditionRun(
        participant_id=pid,
        condition=condition,
        folder=folder,
        events=events,
        trajectory=trajectory,
        bag=bag if bag.is_dir() else None,
    )
