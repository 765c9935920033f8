"""A study folder: created once with its protocol, participants registered in order.

Creating writes ``dataset_description.json``, a byte copy of the protocol and an
empty ``participants.tsv``. Opening an existing folder checks that it was made
with the same protocol (by sha256). A folder is real or simulated for life,
fixed at creation (``"simulated"`` in its description): opening a simulated
study (the demo, a dry run) for a real session, or a real study for a
simulated or dry-run one, is refused. Registering a participant gives it the
next order index and its Latin-square condition order, and refuses an ID that
is already there: an existing participant is never overwritten.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from study.counterbalance import condition_order, participant_count_warning
from study.errors import DataRefusalError, ParticipantError, ParticipantExistsError
from study.protocol import Protocol
from study.storage import (
    ParticipantRow,
    StudyLayout,
    atomic_write,
    make_dirs,
    read_participants,
    validate_participant_id,
    wall_now,
    write_participants,
)

__all__ = ["StudyFolder", "tacnav_version"]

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
        write_participants(layout.participants, [])
        return cls(layout, protocol, simulated)

    def participants(self) -> list[ParticipantRow]:
        return read_participants(self.layout.participants)

    def find(self, participant_id: str) -> ParticipantRow | None:
        pid = validate_participant_id(participant_id)
        return next((r for r in self.participants() if r.participant_id == pid), None)

    def register(self, participant_id: str, *, simulated: bool, dry_run: bool = False) -> ParticipantRow:
        """Add a participant with the next order index and its condition order.

        Parameters
        ----------
        participant_id : str
        simulated : bool
            Any part of the participant's data is simulated (a simulated
            participant, skin or robot, or a dry run).
        dry_run : bool
            Registered by ``tacnav session --dry-run`` (implies ``simulated``).

        Raises
        ------
        ParticipantError
            If the ID is malformed.
        ParticipantExistsError
            If it is already registered (use ``--resume``).
        DataRefusalError
            If ``simulated`` does not match the study's kind.
        """
        pid = validate_participant_id(participant_id)
        simulated = simulated or dry_run
        _check_kind(self.layout.root, self.simulated, simulated)
        rows = self.participants()
        if any(r.participant_id == pid for r in rows) or self.layout.sub(pid).exists():
            raise ParticipantExistsError(
                f"participant {pid!r} already exists in {str(self.layout.root)!r}: "
                "use --resume to continue that session, or choose a new ID"
            )
        index = len(rows)
        row = ParticipantRow(pid, index, condition_order(self.protocol.study.conditions, index), simulated, dry_run)
        make_dirs(self.layout.sub(pid))
        write_participants(self.layout.participants, [*rows, row])
        warning = participant_count_warning(self.protocol.study.conditions, index + 1)
        if warning:
            log.info("%s", warning)
        return row

    def require(self, participant_id: str) -> ParticipantRow:
        """The registered participant, or a :class:`ParticipantError` naming the ID."""
        row = self.find(participant_id)
        if row is None:
            known = [r.participant_id for r in self.participants()]
            raise ParticipantError(
                f"unknown participant {participant_id!r} in {str(self.layout.root)!r}: registered are {known}"
            )
        return row
