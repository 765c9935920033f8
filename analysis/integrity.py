"""Data-integrity facts per participant, for the report's first screen.

From what the study wrote (``docs/data-format.md``), one row per participant:
whether the data is real, simulated or a dry run and which parts were
simulated (``session.json`` provenance); the preflight of each run (its
failed or warned checks); faults (``fault`` events of the condition logs, by
reason); emergency stops (``safety`` events ``estop``, by source: the
console's key or the robot's runstop); resumes (``resume`` events of the
session log) and restarted conditions (``session.json`` restarts). A folder
from before these records shows "not recorded" where it has none.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import pandas as pd

from analysis.loading import Study

__all__ = ["INTEGRITY_COLUMNS", "integrity_table"]

INTEGRITY_COLUMNS = ("participant_id", "data", "simulated_parts", "preflight", "faults", "estops", "resumes",
                     "restarted")
_NOT_RECORDED = "not recorded"


def _counted(counter: Counter[str]) -> str:
    return ", ".join(f"{name} \N{MULTIPLICATION SIGN}{n}" for name, n in sorted(counter.items())) or "none"


def _data_kind(study: Study, pid: str, session: dict[str, Any]) -> str:
    row = study.participants.loc[study.participants["participant_id"] == pid].iloc[0]
    if bool(row.get("dry_run", False)) or session.get("dry_run"):
        return "DRY RUN"
    return "simulated" if bool(row["simulated"]) or session.get("simulated") else "real"


def _simulated_parts(records: list[dict[str, Any]], kind: str) -> str:
    parts = sorted({p for r in records for p in r.get("simulated_components", [])})
    if parts:
        return ", ".join(parts)
    if any("simulated_components" in r for r in records):
        return "none"
    return "all (simulated study)" if kind == "simulated" else _NOT_RECORDED


def _preflight(records: list[dict[str, Any]], kind: str) -> str:
    runs = [r["preflight"] for r in records if r.get("preflight")]
    if not runs:
        return "none (no device to check)" if kind == "simulated" and records else _NOT_RECORDED
    shown = []
    for i, checks in enumerate(runs, start=1):
        bad = [f"{c['name']} {c['status']}: {c['summary']}" for c in checks if c.get("status") != "pass"]
        label = f"run {i}: " if len(runs) > 1 else ""
        shown.append(label + ("all passed" if not bad else "; ".join(bad)))
    return " | ".join(shown)


def integrity_table(study: Study) -> pd.DataFrame:
    """One row per participant (``participants.tsv`` order) with the columns of :data:`INTEGRITY_COLUMNS`."""
    rows = []
    for pid in study.participant_ids:
        session = study.sessions.get(pid, {})
        records = list(session.get("provenance", []))
        kind = _data_kind(study, pid, session)
        events = [e for r in study.runs if r.participant_id == pid for e in r.events]
        faults = Counter(str(e.get("reason")) for e in events if e.get("kind") == "fault")
        estops = Counter(str(e.get("detail") or "?") for e in events
                         if e.get("kind") == "safety" and e.get("reason") == "estop")
        resumes = sum(e.get("kind") == "resume" for e in study.session_events.get(pid, []))
        restarts = session.get("restarts") or {}
        rows.append({
            "participant_id": pid,
            "data": kind,
            "simulated_parts": _simulated_parts(records, kind),
            "preflight": _preflight(records, kind),
            "faults": _counted(faults),
            "estops": _counted(estops),
            "resumes": resumes,
            "restarted": _counted(Counter({str(c): int(n) for c, n in restarts.items()})),
        })
    return pd.DataFrame(rows, columns=list(INTEGRITY_COLUMNS))
