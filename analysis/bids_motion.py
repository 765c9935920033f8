"""One condition run as BIDS motion data: ``_motion.tsv``, ``_channels.tsv``, ``_motion.json``, ``_events.tsv``.

The trajectory table (``sub-<ID>_cond-<c>_trajectory.csv``, one row per
control tick) becomes the motion recording of tracking system ``odom``: the
robot's pose in the room, its measured velocities, the commands that left the
safety gate, and a LATENCY channel with each row's time since the first row
(the ticks of a live session are close to, not exactly, the nominal rate).
The event log becomes ``_events.tsv`` with onsets in s from the first row.
Nothing here imports ``study/``: it reads what :func:`analysis.loading.load_study` read.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from analysis.loading import ConditionRun

__all__ = [
    "CHANNELS", "EVENT_COLUMNS", "TASK", "TRACKSYS", "MotionChannel", "channels_sidecar", "events_sidecar",
    "run_files", "run_stems",
]

TASK = "navigation"
TRACKSYS = "odom"


@dataclass(frozen=True, slots=True)
class MotionChannel:
    """One column of ``_motion.tsv`` (a row of ``_channels.tsv``)."""

    name: str
    source: str  # trajectory column
    component: str
    type: str
    units: str
    reference_frame: str
    description: str


CHANNELS: tuple[MotionChannel, ...] = (
    MotionChannel("base_x", "x", "x", "POS", "m", "room", "robot position in the room frame of the protocol's [room]"),
    MotionChannel("base_y", "y", "y", "POS", "m", "room", "robot position in the room frame"),
    MotionChannel("base_yaw", "yaw", "z", "ORNT", "rad", "room",
                  "robot heading in the room frame, counter-clockwise from +x"),
    MotionChannel("base_linear", "linear", "x", "VEL", "m/s", "base", "measured forward speed (odometry twist)"),
    MotionChannel("base_angular", "angular", "z", "GYRO", "rad/s", "base",
                  "measured yaw rate (odometry twist), positive counter-clockwise"),
    MotionChannel("cmd_linear", "cmd_linear", "n/a", "MISC", "m/s", "base",
                  "commanded forward speed: what left the safety gate on this tick"),
    MotionChannel("cmd_angular", "cmd_angular", "n/a", "MISC", "rad/s", "base",
                  "commanded yaw rate: what left the safety gate on this tick"),
    MotionChannel("latency", "t", "n/a", "LATENCY", "s", "n/a",
                  "time of the row since the first row of the recording (trial clock)"),
)

EVENT_COLUMNS = ("onset", "duration", "trial_type", "value", "t_mono", "t_wall", "detail")

#: The event kinds of docs/data-format.md, as levels of ``trial_type``.
_EVENT_KINDS: dict[str, str] = {
    "trial_start": "the trial began (duration: the whole trial)",
    "trial_end": "the trial ended; value: returned, timeout, aborted or fault",
    "phase": "a task phase was reached; value: its name (duration: until the next phase or the end)",
    "command": "the command that left the safety gate changed; value: 'linear angular' (m/s, rad/s)",
    "intent": "the output filter emitted an intent (tactile); value: the intent",
    "input": "controller input: joystick axes, or recognised voice text",
    "voice_heard": "the recogniser heard something; value: the command, or n/a when rejected",
    "voice_enrolment": "the participant's fitted voice thresholds",
    "safety": "the safety gate acted; value: its reason (estop, watchdog, clamped, nan, ...)",
    "collision": "the robot's footprint touched a wall or obstacle",
    "near_miss": "the footprint came closer than the protocol's near_miss_m",
    "fault": "a device fault; value: its reason",
    "lsl_clock": "the offset between LabStreamingLayer time and the trial clock",
}


def _value(event: Mapping[str, Any]) -> str:
    kind = event.get("kind")
    if kind == "command":
        return f"{event.get('linear', 0.0):.6g} {event.get('angular', 0.0):.6g}"
    for key in ("name", "reason", "intent", "command"):
        if event.get(key) is not None:
            return str(event[key])
    return "n/a"


def _tsv_cell(value: Any) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    text = str(value)
    return text.replace("\t", " ").replace("\n", " ") or "n/a"


def _tsv(header: Sequence[str] | None, rows: Sequence[Sequence[Any]]) -> str:
    lines = [] if header is None else ["\t".join(header)]
    lines += ["\t".join(_tsv_cell(v) for v in row) for row in rows]
    return "\n".join(lines) + "\n"


def events_table(events: Sequence[Mapping[str, Any]], t_first: float) -> str:
    """``_events.tsv``: one row per event, onsets in s from the first motion row.

    ``duration`` is the trial's length for ``trial_start``, the time to the
    next phase (or the trial's end) for ``phase``, and 0 for everything else.
    """
    end = next((float(e["t_mono"]) for e in reversed(events) if e.get("kind") == "trial_end"), None)
    phases = [float(e["t_mono"]) for e in events if e.get("kind") == "phase"]
    rows = []
    for event in events:
        t = float(event["t_mono"])
        duration = 0.0
        if event.get("kind") == "trial_start" and end is not None:
            duration = end - t
        elif event.get("kind") == "phase":
            later = [p for p in phases if p > t] + ([end] if end is not None else [])
            duration = min(later) - t if later else 0.0
        detail = {k: v for k, v in event.items() if k not in ("t_mono", "t_wall", "kind")}
        rows.append([f"{t - t_first:.6f}", f"{duration:.6f}", event.get("kind"), _value(event), f"{t:.6f}",
                     event.get("t_wall"), json.dumps(detail, separators=(",", ":")) if detail else None])
    return _tsv(EVENT_COLUMNS, rows)


def events_sidecar(kinds: Iterable[str]) -> dict[str, Any]:
    """The ``task-navigation_events.json`` sidecar shared by every run (dataset root).

    Parameters
    ----------
    kinds : iterable of str
        Every event kind in the exported runs: each is a level of
        ``trial_type`` (the validator refuses a value that is not), described
        from docs/data-format.md, or generically for a kind tacnav does not know.
    """
    levels = {kind: _EVENT_KINDS.get(kind, f"{kind}: an event of tacnav's event log (docs/data-format.md)")
              for kind in sorted(set(kinds))}
    return {
        "onset": {"Description": "time of the event since the first row of the run's motion recording", "Units": "s"},
        "duration": {"Description": "how long it lasted: the trial for trial_start, the time to the next phase "
                                    "for phase, 0 for point events", "Units": "s"},
        "trial_type": {"Description": "the event's kind in tacnav's event log (docs/data-format.md)",
                       "Levels": levels},
        "value": {"Description": "the event's main value: phase name, end reason, intent, command, fault reason"},
        "t_mono": {"Description": "the trial clock as logged: monotonic time in a live session, simulated "
                                  "time in the demo", "Units": "s"},
        "t_wall": {"Description": "wall-clock time of the event, ISO 8601 UTC"},
        "detail": {"Description": "every other field of the event, as compact JSON"},
    }


def _motion_rows(trajectory: pd.DataFrame) -> tuple[list[list[Any]], float, float]:
    t = trajectory["t"].to_numpy(dtype=float)
    t_first = float(t[0])
    columns = {}
    for ch in CHANNELS:
        raw = pd.to_numeric(trajectory[ch.source], errors="coerce").to_numpy(dtype=float)
        columns[ch.name] = raw - t_first if ch.type == "LATENCY" else raw
    rows = [[None if np.isnan(columns[ch.name][i]) else f"{columns[ch.name][i]:.9g}" for ch in CHANNELS]
            for i in range(len(t))]
    return rows, t_first, float(t[-1] - t_first)


def motion_sidecar(n_rows: int, duration_s: float, *, rate_hz: float, simulated: bool,
                   task_description: str, software_version: str) -> dict[str, Any]:
    """``_motion.json`` of one run."""
    counts: dict[str, int] = {}
    for ch in CHANNELS:
        counts[ch.type] = counts.get(ch.type, 0) + 1
    sidecar: dict[str, Any] = {
        "TaskName": TASK,
        "TaskDescription": task_description,
        "SamplingFrequency": rate_hz,
        "SamplingFrequencyEffective": round((n_rows - 1) / duration_s, 6) if duration_s > 0 else "n/a",
        "RecordingDuration": round(duration_s, 6),
        "TrackingSystemName": ("simulated Stretch 3 base (tacnav sim link): wheel odometry" if simulated else
                               "Hello Robot Stretch 3 wheel odometry (/odom), placed in the room at the start pose"),
        "Manufacturer": "Hello Robot" if not simulated else "n/a (simulated)",
        "ManufacturersModelName": "Stretch 3" if not simulated else "n/a (simulated)",
        "MotionChannelCount": len(CHANNELS),
        "MissingValues": "n/a",
        "TrackedPointsCount": 1,
        "SubjectArtefactDescription": "n/a",
        "SoftwareVersions": f"tacnav {software_version}",
    }
    for kind in ("ACCEL", "ANGACCEL", "GYRO", "JNTANG", "LATENCY", "MAGN", "MISC", "ORNT", "POS", "VEL"):
        sidecar[f"{kind}ChannelCount"] = counts.get(kind, 0)
    return sidecar


def channels_table() -> str:
    """``_channels.tsv`` (the same for every run)."""
    header = ("name", "component", "type", "tracked_point", "units", "reference_frame", "description")
    rows = [[ch.name, ch.component, ch.type, "base_link", ch.units, ch.reference_frame, ch.description]
            for ch in CHANNELS]
    return _tsv(header, rows)


def channels_sidecar() -> dict[str, Any]:
    """``task-navigation_tracksys-odom_channels.json``: the reference frames (dataset root)."""
    return {
        "reference_frame": {
            "Description": "the frame a channel's values are expressed in",
            "Levels": {
                "room": {"Description": "the study room seen from above: origin at a corner, x and y along its "
                                        "walls (the protocol's [room]), z up",
                         "SpatialAxes": "n/a", "RotationRule": "right-hand", "RotationOrder": "n/a"},
                "base": {"Description": "the robot base (base_link): x forward, y left, z up (REP 103)",
                         "SpatialAxes": "FLU", "RotationRule": "right-hand", "RotationOrder": "n/a"},
                "n/a": {"Description": "not a spatial quantity"},
            },
        },
    }


def run_stems(participant_id: str, condition: str) -> tuple[str, str]:
    """The file stems of one run: (motion, events), entities in the BIDS order.

    ``sub-<ID>_task-navigation_tracksys-odom_acq-<c>`` for the motion files,
    ``sub-<ID>_task-navigation_acq-<c>`` for the events.
    """
    return (f"{participant_id}_task-{TASK}_tracksys-{TRACKSYS}_acq-{condition}",
            f"{participant_id}_task-{TASK}_acq-{condition}")


def run_files(run: ConditionRun, *, rate_hz: float, simulated: bool, task_description: str,
              software_version: str) -> dict[str, str]:
    """The BIDS files of one finished run, name (under ``sub-<ID>/motion/``) -> text.

    Parameters
    ----------
    run : ConditionRun
        A finished run with a trajectory.
    rate_hz : float
        The protocol's control rate (one trajectory row per tick), Hz.
    simulated : bool
        Says so in ``_motion.json``.
    task_description : str
        ``TaskDescription`` of ``_motion.json``.
    software_version : str
        The tacnav version that recorded the run (``SoftwareVersions``).

    Raises
    ------
    ValueError
        If the run has no trajectory rows.
    """
    if run.trajectory is None or run.trajectory.empty:
        raise ValueError(f"{run.folder}: no trajectory rows to export")
    rows, t_first, duration = _motion_rows(run.trajectory)
    motion, events = run_stems(run.participant_id, run.condition)
    sidecar = motion_sidecar(len(rows), duration, rate_hz=rate_hz, simulated=simulated,
                             task_description=task_description, software_version=software_version)
    return {
        f"{motion}_motion.tsv": _tsv(None, rows),
        f"{motion}_channels.tsv": channels_table(),
        f"{motion}_motion.json": json.dumps(sidecar, indent=2) + "\n",
        f"{events}_events.tsv": events_table(run.events, t_first),
    }
