"""A study folder: created once with its protocol, participants registered in order.

Creating writes ``dataset_description.json``, a byte copy of the protocol, an
empty ``participants.tsv`` and ``participants.json`` (what each of its columns
means, the protocol's participant fields included). Opening an existing folder
checks that it was made with the same protocol (by sha256). A folder is real
or simulated for life, fixed at creation (``"simulated"`` in its
description): opening a simulated study (the demo, a dry run) for a real
session, or a real study for a simulated or dry-run one, is refused.
Registering a participant gives it the next order index, the least-used
Latin-square row among the active participants
(:func:`study.counterbalance.next_row`) and the protocol's participant
fields; an ID that is already there is refused: an existing participant is
never overwritten. Withdrawing keeps every file, marks the row withdrawn and
frees its Latin-square row.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from study.counterbalance import next_row, participant_count_warning
from study.errors import DataRefusalError, ParticipantError, ParticipantExistsError, UsageError
from study.protocol import Protocol
from study.storage import (
    EventLog,
    ParticipantRow,
    StudyLayout,
    atomic_write,
    make_dirs,
    read_participants,
    to_json,
    validate_participant_id,
    wall_now,
    write_participants,
)

__all__ = ["StudyFolder", "participants_sidecar", "tacnav_version"]

log = logging.getLogger(__name__)


def tacnav_version() -> str:
    """The installed tacnav's version ("unknown" from a bare checkout)."""
    try:
        return version("tacnav")
    except PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "unknown"


def _check_kind(root: Path, folder_simulated: bool, simulated: bool) -> None:
    """Refuse to mix real and simulated data in one study folder."""
    if folder_simulated and not simulated:
        raise DataRefusalError(
            f"study folder {str(root)!r} is a simulated study (the demo or a dry run): a real participant "
            "cannot join it; choose another --out for real sessions"
        )
    if simulated and not folder_simulated:
        raise DataRefusalError(
            f"study folder {str(root)!r} is a real study: a simulated or dry-run participant cannot join it; "
            "use another --out (a dry run's default is data/<study>-dry-run)"
        )


_COLUMN_DESCRIPTIONS: dict[str, dict[str, object]] = {
    "participant_id": {"Description": "Pseudonymous participant label (sub-<ID>)"},
    "order_index": {"Description": "Order of registration in this study, from 0"},
    "condition_order": {"Description": "The participant's row of the balanced Latin square: conditions in run order"},
    "simulated": {"Description": "true for a simulated participant (tacnav demo, dry runs)",
                  "Levels": {"true": "simulated", "false": "a person"}},
    "dry_run": {"Description": "true for a dry run (tacnav session --dry-run): simulated parts or no real participant",
                "Levels": {"true": "dry run", "false": "a study session"}},
    "status": {"Description": "Whether the participant is in the study",
               "Levels": {"active": "in the study", "withdrawn": "withdrew: data kept, left out of the analysis "
                          "by default, Latin-square row given to the next registration"}},
    "withdrawn_wall": {"Description": "When the participant withdrew (ISO 8601 UTC); empty if not"},
}


def participants_sidecar(protocol: Protocol) -> dict[str, dict[str, object]]:
    """``participants.json``: a BIDS description of every ``participants.tsv`` column."""
    out = dict(_COLUMN_DESCRIPTIONS)
    for f in protocol.participant_fields:
        entry: dict[str, object] = {"Description": f.description}
        if f.levels:
            entry["Levels"] = {level: level for level in (*f.levels, "n/a")}
        out[f.key] = entry
    return out


@dataclass(frozen=True, slots=True)
class StudyFolder:
    """An open study folder bound to its protocol."""

    layout: StudyLayout
    protocol: Protocol
    simulated: bool

    @classmethod
    def open_existing(cls, root: str | Path, protocol: Protocol, *, simulated: bool) -> StudyFolder | None:
        """Open ``root`` if it is a study made with ``protocol``; None if it is absent or empty. Writes nothing.

        Raises
        ------
        DataRefusalError
            If ``root`` holds a study made with another protocol file, a study
            whose real/simulated kind is not ``simulated``, or is a non-empty
            folder that is not a study.
        """
        layout = StudyLayout(Path(root))
        if layout.description.exists():
            desc = json.loads(layout.description.read_text())
            if desc.get("protocol_sha256") != protocol.sha256:
                raise DataRefusalError(
                    f"study folder {str(layout.root)!r} was made with protocol sha256 "
                    f"{desc.get('protocol_sha256')!r}, not {protocol.sha256!r} ({protocol.path}): "
                    "use a new folder for a changed protocol"
                )
            folder_simulated = desc.get("simulated") is True  # a folder that does not say so is real
            _check_kind(layout.root, folder_simulated, simulated)
            return cls(layout, protocol, folder_simulated)
        if layout.root.exists() and any(layout.root.iterdir()):
            raise DataRefusalError(f"{str(layout.root)!r} is not empty and not a study folder: choose another --out")
        return None

    @classmethod
    def open_or_create(cls, root: str | Path, protocol: Protocol, *, simulated: bool) -> StudyFolder:
        """Open ``root`` if it is a study made with ``protocol``, else create it.

        Raises
        ------
        DataRefusalError
            As :meth:`open_existing`.
        """
        existing = cls.open_existing(root, protocol, simulated=simulated)
        if existing is not None:
            return existing
        layout = StudyLayout(Path(root))
        make_dirs(layout.root)
        atomic_write(layout.protocol_copy, protocol.path.read_bytes())
        atomic_write(
            layout.description,
            json.dumps(
                {
                    "name": protocol.study.name,
                    "simulated": simulated,
                    "protocol_file": protocol.path.name,
                    "protocol_sha256": protocol.sha256,
                    "tacnav_version": tacnav_version(),
                    "created_wall": wall_now(),
                },
                indent=2,
            )
            + "\n",
        )
        folder = cls(layout, protocol, simulated)
        folder._write_participants([])
        return folder

    def _write_participants(self, rows: list[ParticipantRow]) -> None:
        """``participants.tsv`` (atomic), and its sidecar ``participants.json`` if missing."""
        write_participants(self.layout.participants, rows, [f.key for f in self.protocol.participant_fields])
        if not self.layout.participants_sidecar.exists():
            atomic_write(
                self.layout.participants_sidecar, json.dumps(participants_sidecar(self.protocol), indent=2) + "\n"
            )

    @classmethod
    def open(cls, root: str | Path) -> StudyFolder:
        """Open an existing study folder with the protocol copy it keeps (never creates one).

        Raises
        ------
        UsageError
            If ``root`` is not a study folder.
        """
        from study.protocol import load_protocol

        layout = StudyLayout(Path(root))
        if not layout.description.exists() or not layout.protocol_copy.exists():
            raise UsageError(
                f"{str(layout.root)!r} is not a study folder (no dataset_description.json and protocol.toml)"
            )
        simulated = json.loads(layout.description.read_text()).get("simulated") is True  # its own kind
        folder = cls.open_existing(layout.root, load_protocol(layout.protocol_copy), simulated=simulated)
        assert folder is not None  # the description exists
        return folder

    def participants(self) -> list[ParticipantRow]:
        return read_participants(self.layout.participants)

    def find(self, participant_id: str) -> ParticipantRow | None:
        pid = validate_participant_id(participant_id)
        return next((r for r in self.participants() if r.participant_id == pid), None)

    def register(
        self, participant_id: str, *, simulated: bool, dry_run: bool = False, info: dict[str, str] | None = None
    ) -> ParticipantRow:
        """Add a participant with the next order index and the least-used Latin-square row.

        Parameters
        ----------
        participant_id : str
        simulated : bool
            Any part of the participant's data is simulated (a simulated
            participant, skin or robot, or a dry run).
        dry_run : bool
            Registered by ``tacnav session --dry-run`` (implies ``simulated``).
        info : dict, optional
            The protocol's participant fields (key -> value); a field not
            given is ``"n/a"``.

        Raises
        ------
        ParticipantError
            If the ID is malformed, or a field is unknown or has a value its levels do not allow.
        ParticipantExistsError
            If it is already registered (use ``--resume``).
        DataRefusalError
            If ``simulated`` does not match the study's kind.
        """
        pid = validate_participant_id(participant_id)
        simulated = simulated or dry_run
        _check_kind(self.layout.root, self.simulated, simulated)
        fields = self.check_info(info or {})
        rows = self.participants()
        if any(r.participant_id == pid for r in rows) or self.layout.sub(pid).exists():
            raise ParticipantExistsError(
                f"participant {pid!r} already exists in {str(self.layout.root)!r}: "
                "use --resume to continue that session, or choose a new ID"
            )
        active = [r.condition_order for r in rows if r.active]
        _, order = next_row(self.protocol.study.conditions, active)
        row = ParticipantRow(pid, len(rows), order, simulated, dry_run, info=fields)
        make_dirs(self.layout.sub(pid))
        self._write_participants([*rows, row])
        warning = participant_count_warning(self.protocol.study.conditions, len(active) + 1)
        if warning:
            log.info("%s", warning)
        return row

    def check_info(self, info: dict[str, str]) -> dict[str, str]:
        """The participant fields in protocol order, each checked; a missing one is ``"n/a"``.

        Raises
        ------
        ParticipantError
            For a key the protocol does not define, or a value its levels do not allow.
        """
        specs = {f.key: f for f in self.protocol.participant_fields}
        unknown = sorted(set(info) - set(specs))
        if unknown:
            raise ParticipantError(
                f"participant field(s) {unknown!r} are not in the protocol's [participants].fields {list(specs)}"
            )
        return {key: spec.check(info[key]) if key in info else "n/a" for key, spec in specs.items()}

    def withdraw(self, participant_id: str, reason: str) -> ParticipantRow:
        """Mark a participant withdrawn: every file is kept, their Latin-square row is free again.

        The reason and the session state at withdrawal go to
        ``sub-<ID>/sub-<ID>_withdrawal.json`` and the participant's event log;
        ``participants.tsv`` gets ``status = withdrawn`` and the time.

        Raises
        ------
        ParticipantError
            If the participant is unknown or already withdrawn, or the reason is empty.
        """
        row = self.require(participant_id)
        pid = row.participant_id
        if not reason.strip():
            raise ParticipantError(f"withdrawing {pid!r}: --reason is empty; expected a short text")
        if not row.active:
            raise ParticipantError(f"participant {pid!r} already withdrew ({row.withdrawn_wall}); nothing changed")
        when = wall_now()
        session = self.layout.session_json(pid)
        state = json.loads(session.read_text()) if session.exists() else None
        record = {"participant_id": f"sub-{pid}", "withdrawn_wall": when, "reason": reason.strip(),
                  "state": None if state is None else state.get("state"),
                  "completed": [] if state is None else state.get("completed", []),
                  "rated": [] if state is None else state.get("rated", state.get("completed", []))}
        make_dirs(self.layout.sub(pid))
        atomic_write(self.layout.withdrawal(pid), to_json(record) + "\n")
        with EventLog(self.layout.session_events(pid)) as events:
            events("withdrawn", reason=record["reason"], state=record["state"])
        rows = [r if r.participant_id != pid else dataclasses.replace(r, status="withdrawn", withdrawn_wall=when)
                for r in self.participants()]
        self._write_participants(rows)
        log.info("participant %s withdrawn; their order %s is free for the next registration", pid, row.condition_order)
        return next(r for r in rows if r.participant_id == pid)

    def require(self, participant_id: str) -> ParticipantRow:
        """The registered participant, or a :class:`ParticipantError` naming the ID."""
        row = self.find(participant_id)
        if row is None:
            known = [r.participant_id for r in self.participants()]
            raise ParticipantError(
                f"unknown participant {participant_id!r} in {str(self.layout.root)!r}: registered are {known}"
            )
        return row
