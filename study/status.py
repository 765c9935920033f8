"""Where a study stands: each participant's progress and the order the next one gets (``tacnav status``)."""

from __future__ import annotations

import json
from dataclasses import dataclass

from study.counterbalance import balanced_latin_square, next_row, row_usage
from study.registry import StudyFolder

__all__ = ["ParticipantStatus", "StudyStatus", "format_status", "study_status"]


@dataclass(frozen=True, slots=True)
class ParticipantStatus:
    """One participant: ``progress`` is "done", "in progress", "registered" (no session yet) or "withdrawn"."""

    participant_id: str
    condition_order: tuple[str, ...]
    progress: str
    state: str | None
    current: str | None
    trials_done: int
    rated: int
    simulated: bool
    withdrawn_wall: str


@dataclass(frozen=True, slots=True)
class StudyStatus:
    """The participants, how many active ones use each Latin-square row, and the next participant's order."""

    participants: list[ParticipantStatus]
    rows: list[tuple[str, ...]]
    row_usage: list[int]
    next_row: int
    next_order: tuple[str, ...]


def study_status(study: StudyFolder) -> StudyStatus:
    """Read ``participants.tsv`` and each ``session.json``; nothing is written."""
    people = []
    for row in study.participants():
        path = study.layout.session_json(row.participant_id)
        model = json.loads(path.read_text()) if path.exists() else {}
        state = model.get("state")
        if not row.active:
            progress = "withdrawn"
        elif state is None:
            progress = "registered"
        else:
            progress = "done" if state == "done" else "in progress"
        completed = model.get("completed", [])
        people.append(ParticipantStatus(
            participant_id=row.participant_id, condition_order=row.condition_order, progress=progress, state=state,
            current=model.get("current"), trials_done=len(completed), rated=len(model.get("rated", completed)),
            simulated=row.simulated, withdrawn_wall=row.withdrawn_wall,
        ))
    conditions = study.protocol.study.conditions
    active = [r.condition_order for r in study.participants() if r.active]
    index, order = next_row(conditions, active)
    return StudyStatus(people, balanced_latin_square(conditions), row_usage(conditions, active), index, order)


def format_status(status: StudyStatus, n_conditions: int) -> str:
    """The status as plain text: one line per participant, the row usage, the next order."""
    lines = [f"{'participant':<12} {'order':<28} {'status':<12} where"]
    for p in status.participants:
        if p.progress == "withdrawn":
            where = f"withdrew {p.withdrawn_wall}"
        elif p.progress == "in progress":
            where = (f"{p.state}" + (f" {p.current}" if p.current else "")
                     + f"; trials {p.trials_done}/{n_conditions}, rated {p.rated}/{n_conditions}")
        elif p.progress == "done":
            where = f"trials {p.trials_done}/{n_conditions}, rated {p.rated}/{n_conditions}"
        else:
            where = "not started"
        sim = " (simulated)" if p.simulated else ""
        lines.append(f"sub-{p.participant_id:<8} {','.join(p.condition_order):<28} {p.progress:<12} {where}{sim}")
    if not status.participants:
        lines.append("(no participants yet)")
    lines.append("")
    lines.append("Latin-square rows (active participants per row):")
    for k, (row, used) in enumerate(zip(status.rows, status.row_usage, strict=True)):
        lines.append(f"  row {k}: {','.join(row):<28} {used}")
    lines.append(f"next participant: row {status.next_row}, order {', '.join(status.next_order)}")
    return "\n".join(lines)
