"""Crash-safe study storage: BIDS-style paths, atomic files, an append-only event log.

Everything that is not append-only is written atomically (a temporary file in
the same folder, fsync, rename, fsync of the folder), so a kill at any moment
leaves either the old or the new file, never half of one. The event log is
append-only JSONL: one ``os.write`` per event on an ``O_APPEND`` descriptor
(so a killed process leaves whole lines), fsync at every task boundary. A full
disk gives one :class:`~study.errors.StorageError` line and leaves what was on
disk as it was. The layout is the contract in ``docs/data-format.md``.
"""

from __future__ import annotations

import csv
import datetime as dt
import enum
import errno
import io
import json
import logging
import os
import re
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from interfaces.clock import Clock, MonotonicClock
from study.errors import ParticipantError, StorageError
from study.timebase import TimeBase

__all__ = [
    "BOUNDARY_KINDS",
    "PARTICIPANT_COLUMNS",
    "PARTICIPANT_STATUSES",
    "EventLog",
    "ParticipantRow",
    "StudyLayout",
    "TsvAppender",
    "atomic_write",
    "read_events",
    "read_participants",
    "validate_participant_id",
    "write_participants",
]

log = logging.getLogger(__name__)

_ID = re.compile(r"[A-Za-z0-9]{1,16}")
#: Event kinds after which the log is fsynced (the task boundaries).
BOUNDARY_KINDS = frozenset(
    {"trial_start", "trial_end", "phase", "state", "fault", "calibration", "ratings", "tlx_pairs", "resume"}
)


def validate_participant_id(participant_id: str) -> str:
    """Check a pseudonymous participant ID: 1-16 ASCII letters and digits.

    A ``sub-`` prefix is accepted and removed. Returns the bare ID.

    Raises
    ------
    ParticipantError
        If the ID is empty, too long, or holds anything but letters and digits
        (no path characters, spaces or dots).
    """
    if not isinstance(participant_id, str):
        raise ParticipantError(f"participant ID {participant_id!r}: expected a string")
    bare = participant_id.removeprefix("sub-")
    if not _ID.fullmatch(bare):
        raise ParticipantError(
            f"participant ID {participant_id!r}: expected 1 to 16 letters and digits "
            "(pseudonymous, no spaces or path characters), e.g. 'P01'"
        )
    return bare


def _storage_error(path: Path, exc: OSError) -> StorageError:
    if exc.errno == errno.ENOSPC:
        return StorageError(f"disk full while writing {str(path)!r}: nothing was overwritten; free space and retry")
    return StorageError(f"cannot write {str(path)!r}: {exc.strerror or exc}")


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename).

    Raises
    ------
    StorageError
        On a full disk or any other write error; ``path`` is then unchanged.
    """
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    tmp: str | None = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            view = memoryview(payload)
            while view:
                view = view[os.write(fd, view) :]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
        tmp = None
        _fsync_dir(path.parent)
    except OSError as exc:
        raise _storage_error(path, exc) from exc
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    return path


def _json_default(value: Any) -> Any:
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "_asdict"):
        return value._asdict()
    raise TypeError(f"event field {value!r} is not JSON-serialisable")


def to_json(value: Any) -> str:
    """Compact JSON for events and reports (Enums, numpy values and paths allowed)."""
    return json.dumps(value, default=_json_default, separators=(",", ":"))


def wall_now() -> str:
    """Current wall-clock time, ISO 8601 UTC with microseconds."""
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="microseconds").replace("+00:00", "Z")


class _AppendFile:
    """An O_APPEND file written one whole record per ``os.write``; rolled back on error."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self._fd: int | None = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        except OSError as exc:
            raise _storage_error(path, exc) from exc

    def append(self, data: bytes) -> None:
        if self._fd is None:
            raise StorageError(f"{str(self.path)!r} is closed")
        size = os.fstat(self._fd).st_size
        try:
            written = os.write(self._fd, data)
            if written != len(data):  # short write: the disk is full
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        except OSError as exc:
            try:
                os.ftruncate(self._fd, size)  # no half line left behind
            except OSError:
                pass
            raise _storage_error(self.path, exc) from exc

    def sync(self) -> None:
        if self._fd is not None:
            try:
                os.fsync(self._fd)
            except OSError as exc:
                raise _storage_error(self.path, exc) from exc

    def close(self) -> None:
        if self._fd is not None:
            try:
                os.fsync(self._fd)
            finally:
                os.close(self._fd)
                self._fd = None


class EventLog:
    """Append-only JSONL event log; also an :class:`~interfaces.events.EventSink`.

    Each line is ``{"t_mono", "t_wall", "kind", **fields}``. ``t_mono`` comes
    from ``clock`` (monotonic, or simulated time in the demo), s; ``t_wall`` is
    ISO 8601 UTC: from :attr:`time_base` once a trial set it (so it agrees
    with the trial's bag and trajectory), the wall clock before. The file is
    fsynced after every event whose kind is in :data:`BOUNDARY_KINDS` and on
    :meth:`sync` / :meth:`close`.

    Parameters
    ----------
    path : Path
        The ``*_events.jsonl`` file (created, or appended to).
    clock : Clock
        Source of ``t_mono``.
    """

    def __init__(self, path: str | Path, clock: Clock | None = None) -> None:
        self.path = Path(path)
        self.clock: Clock = clock if clock is not None else MonotonicClock()
        self.time_base: TimeBase | None = None  # set at a trial's start (TrialRecorder.begin)
        self._file = _AppendFile(self.path)

    def __call__(self, kind: str, /, **fields: Any) -> None:
        t = self.clock.now()
        wall = wall_now() if self.time_base is None else self.time_base.iso(t)
        record = {"t_mono": t, "t_wall": wall, "kind": kind, **fields}
        self._file.append((to_json(record) + "\n").encode("utf-8"))
        if kind in BOUNDARY_KINDS:
            self._file.sync()

    def sync(self) -> None:
        """fsync what was written so far (a task boundary)."""
        self._file.sync()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> EventLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_events(path: str | Path) -> list[dict[str, Any]]:
    """Read an event log; a torn last line (a killed writer) is ignored."""
    events = []
    lines = Path(path).read_bytes().split(b"\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            events.append(json.loads(line))
        except json.JSONDecodeError:
            if i == len(lines) - 1:
                log.warning("%s: ignoring a torn last line", path)
                break
            raise
    return events


class TsvAppender:
    """A tidy table written append-only, one row per ``os.write`` (CSV or TSV).

    Parameters
    ----------
    path : Path
        Created with a header row if new; appended to otherwise.
    columns : sequence of str
        Column names, in order.
    delimiter : str
        ``","`` for CSV, ``"\\t"`` for TSV.
    formats : mapping of str to callable, optional
        Column -> how its numbers are written (default ``%.6g``; e.g. ``repr``
        for a time stamp that must keep full precision).
    """

    def __init__(
        self,
        path: str | Path,
        columns: Sequence[str],
        delimiter: str = ",",
        formats: Mapping[str, Callable[[float], str]] | None = None,
    ) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self.delimiter = delimiter
        self._formats = [(formats or {}).get(c, _short) for c in self.columns]
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._file = _AppendFile(self.path)
        if new:
            self._file.append(self._line(self.columns))

    def _line(self, values: Iterable[Any], formats: Iterable[Callable[[float], str]] | None = None) -> bytes:
        buf = io.StringIO()
        shown = formats if formats is not None else (_short for _ in self.columns)
        csv.writer(buf, delimiter=self.delimiter, lineterminator="\n").writerow(
            "" if v is None else (fmt(v) if isinstance(v, float) else v) for v, fmt in zip(values, shown, strict=True)
        )
        return buf.getvalue().encode("utf-8")

    def append(self, row: Mapping[str, Any]) -> None:
        self._file.append(self._line((row.get(c) for c in self.columns), self._formats))

    def sync(self) -> None:
        self._file.sync()

    def close(self) -> None:
        self._file.close()


def _short(value: float) -> str:
    return f"{value:.6g}"


PARTICIPANT_STATUSES = ("active", "withdrawn")


@dataclass(frozen=True, slots=True)
class ParticipantRow:
    """One line of ``participants.tsv``.

    Attributes
    ----------
    participant_id : str
        Bare ID, without ``sub-``.
    order_index : int
        Order of registration, 0-based (unique).
    condition_order : tuple of str
        The participant's row of the balanced Latin square.
    simulated : bool
    dry_run : bool
        Registered by ``tacnav session --dry-run``.
    status : {"active", "withdrawn"}
        A withdrawn participant's data is kept; the analysis leaves them out
        by default and their Latin-square row goes to the next registration.
    withdrawn_wall : str
        When they withdrew (ISO 8601 UTC), else "". The reason is kept in the
        participant's folder (``sub-<ID>_withdrawal.json``), not in this
        table, which is what a shared dataset carries.
    info : mapping of str to str
        The protocol's participant fields (``[participants].fields``: age
        band, handedness, ...), ``"n/a"`` when not given.
    """

    participant_id: str
    order_index: int
    condition_order: tuple[str, ...]
    simulated: bool
    dry_run: bool = False  # a dry run (tacnav session --dry-run): simulated parts or no real participant
    status: str = "active"
    withdrawn_wall: str = ""
    info: Mapping[str, str] = field(default_factory=dict)

    @property
    def active(self) -> bool:
        return self.status == "active"


PARTICIPANT_COLUMNS = (
    "participant_id", "order_index", "condition_order", "simulated", "dry_run", "status", "withdrawn_wall",
)


def read_participants(path: str | Path) -> list[ParticipantRow]:
    """Read ``participants.tsv`` (empty list when the file does not exist).

    A file written before ``status`` existed reads as every participant
    active; columns beyond :data:`PARTICIPANT_COLUMNS` are the participant fields.
    """
    path = Path(path)
    if not path.exists():
        return []
    rows = []
    with path.open(newline="") as f:
        for rec in csv.DictReader(f, delimiter="\t"):
            rows.append(
                ParticipantRow(
                    participant_id=rec["participant_id"].removeprefix("sub-"),
                    order_index=int(rec["order_index"]),
                    condition_order=tuple(rec["condition_order"].split(",")),
                    simulated=rec["simulated"].lower() == "true",
                    dry_run=(rec.get("dry_run") or "false").lower() == "true",  # absent in older folders
                    status=rec.get("status") or "active",
                    withdrawn_wall=rec.get("withdrawn_wall") or "",
                    info={k: v for k, v in rec.items() if k not in PARTICIPANT_COLUMNS},
                )
            )
    return rows


def write_participants(path: str | Path, rows: Sequence[ParticipantRow], fields: Sequence[str] = ()) -> Path:
    """Rewrite ``participants.tsv`` atomically.

    ``fields`` are the participant fields' columns, in order (the protocol's
    ``[participants].fields``); any other field a row carries follows them. A
    missing value is written ``n/a``.
    """
    columns = list(fields) + [k for r in rows for k in r.info if k not in fields]
    columns = list(dict.fromkeys(columns))
    buf = io.StringIO()
    w = csv.writer(buf, delimiter="\t", lineterminator="\n")
    w.writerow([*PARTICIPANT_COLUMNS, *columns])
    for r in rows:
        w.writerow([f"sub-{r.participant_id}", r.order_index, ",".join(r.condition_order), str(r.simulated).lower(),
                    str(r.dry_run).lower(), r.status, r.withdrawn_wall, *(r.info.get(k, "n/a") for k in columns)])
    return atomic_write(path, buf.getvalue())


@dataclass(frozen=True, slots=True)
class StudyLayout:
    """Where each file of a study goes (``docs/data-format.md``).

    Parameters
    ----------
    root : Path
        The study folder.
    """

    root: Path

    @property
    def description(self) -> Path:
        return self.root / "dataset_description.json"

    @property
    def protocol_copy(self) -> Path:
        return self.root / "protocol.toml"

    @property
    def participants(self) -> Path:
        return self.root / "participants.tsv"

    @property
    def participants_sidecar(self) -> Path:
        """``participants.json``: what each column of ``participants.tsv`` means (BIDS)."""
        return self.root / "participants.json"

    def withdrawal(self, pid: str) -> Path:
        """``sub-<ID>/sub-<ID>_withdrawal.json``: when and why a participant withdrew."""
        return self.sub(pid) / f"sub-{pid}_withdrawal.json"

    def sub(self, pid: str) -> Path:
        return self.root / f"sub-{validate_participant_id(pid)}"

    def session_json(self, pid: str) -> Path:
        return self.sub(pid) / "session.json"

    def session_log(self, pid: str) -> Path:
        """The session's log file (INFO and above, ISO time stamps; ``study.session_log``)."""
        return self.sub(pid) / f"sub-{pid}_session.log"

    def session_events(self, pid: str) -> Path:
        return self.sub(pid) / f"sub-{pid}_events.jsonl"

    def calib_dir(self, pid: str) -> Path:
        return self.sub(pid) / "calib"

    def calib_file(self, pid: str, what: str) -> Path:
        """``what`` in {"windows.npz", "model.skops", "report.json", "tare.npz", "voice-enrolment.json"}."""
        return self.calib_dir(pid) / f"sub-{pid}_calib-{what}"

    def cond_dir(self, pid: str, condition: str) -> Path:
        return self.sub(pid) / f"cond-{condition}"

    def cond_file(self, pid: str, condition: str, what: str) -> Path:
        """``what`` in {"events.jsonl", "bag", "trajectory.csv", "ratings.tsv"}."""
        return self.cond_dir(pid, condition) / f"sub-{pid}_cond-{condition}_{what}"

    def aborted_dirs(self, pid: str, condition: str) -> list[Path]:
        return sorted(self.sub(pid).glob(f"cond-{condition}.aborted-*"))

    def set_aside(self, folder: Path) -> Path | None:
        """Rename an unfinished folder to ``<name>.aborted-<n>`` (an empty one is just removed)."""
        if not folder.exists():
            return None
        if not any(folder.iterdir()):
            folder.rmdir()  # nothing was recorded in it
            return None
        n = 1
        while (target := folder.with_name(f"{folder.name}.aborted-{n}")).exists():
            n += 1
        try:
            os.replace(folder, target)
            _fsync_dir(folder.parent)
        except OSError as exc:
            raise _storage_error(target, exc) from exc
        log.info("kept unfinished %s aside as %s", folder.name, target.name)
        return target

    def iter_participant_dirs(self) -> Iterator[Path]:
        return iter(sorted(p for p in self.root.glob("sub-*") if p.is_dir()))


def make_dirs(path: Path) -> Path:
    """``mkdir -p`` with a one-line :class:`StorageError`."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _storage_error(path, exc) from exc
    return path
