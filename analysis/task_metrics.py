"""Navigation-task metrics of each run, from its bag and event log.

Definitions (also in ``docs/analysis.md``):

- Phase times come from the ``phase`` events: outbound = start -> reached_table,
  pickup = reached_table -> picked_bottle, return = picked_bottle -> returned,
  total = start -> returned (``start`` defaults to ``trial_start``). A run that
  did not return has no total (NaN) and its ``end_reason`` says why.
- Odometry and commands come from the bag (``/odom``, ``/stretch/cmd_vel``);
  if the bag is missing or unreadable, from the trajectory CSV, and the
  ``source`` column says so. Odometry is put in the room frame: a first pose
  already inside the start area is taken as room coordinates, otherwise the
  first pose is anchored at the room's start pose (the robot starts there).
- Path length: summed distance between successive odometry positions from
  start to the end of the run, m.
- Time stopped: time with measured speed below ``STOPPED_LINEAR`` and yaw rate
  below ``STOPPED_ANGULAR``, outside the pickup phase, s.
- Commands: a command is a change of the commanded motion (forward/backward x
  left/straight/right) to a moving state; changes of speed within one motion do
  not count. A stop is a change from a moving command to zero.
- Collisions and near misses: from the room model's clearance of the footprint
  at each odometry pose. A collision is an episode (consecutive samples) with
  clearance <= 0; a near miss an episode with 0 < clearance < ``near_miss_m``
  that never touched. The events the study logged live are counted too.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from analysis.bags import read_bag
from analysis.loading import ConditionRun, Study, StudyDataError
from interfaces.types import Pose2D

__all__ = [
    "METRICS",
    "STOPPED_ANGULAR",
    "STOPPED_LINEAR",
    "MetricInfo",
    "Trace",
    "clearance_episodes",
    "count_commands",
    "load_traces",
    "phase_times",
    "run_metrics",
    "run_trace",
    "task_metrics",
]

log = logging.getLogger(__name__)

STOPPED_LINEAR = 0.01  # m/s
STOPPED_ANGULAR = 0.02  # rad/s
_COMMAND_EPS = 1e-3  # m/s or rad/s: smaller commanded components count as zero


class RoomLike(Protocol):
    """What the metrics need of ``interfaces.stretch.room.Room`` (read-only: a Room is frozen)."""

    @property
    def start(self) -> Any: ...

    @property
    def start_radius(self) -> float: ...

    @property
    def near_miss_m(self) -> float: ...

    def clearance(self, pose: Sequence[float]) -> float: ...

    def locate(self, odom_pose: Any, origin: Any = ...) -> Any: ...


@dataclass(frozen=True, slots=True)
class MetricInfo:
    """How a task metric is shown: label, unit, and whether lower is better."""

    label: str
    unit: str
    lower_is_better: bool = True


METRICS: dict[str, MetricInfo] = {
    "time_total_s": MetricInfo("Completion time", "s"),
    "time_outbound_s": MetricInfo("Time to the table", "s"),
    "time_pickup_s": MetricInfo("Pickup time", "s"),
    "time_return_s": MetricInfo("Time back", "s"),
    "path_length_m": MetricInfo("Path length", "m"),
    "time_stopped_s": MetricInfo("Time stopped", "s"),
    "n_commands": MetricInfo("Commands", "count"),
    "n_stops": MetricInfo("Stops", "count"),
    "n_collisions": MetricInfo("Collisions", "count"),
    "n_near_misses": MetricInfo("Near misses", "count"),
    "min_clearance_m": MetricInfo("Smallest clearance", "m", lower_is_better=False),
}
"""The per-run metrics, in report order."""


@dataclass(frozen=True)
class Trace:
    """A run's odometry (room frame) and commands.

    Attributes
    ----------
    odom : DataFrame
        t (s), x, y (m, room frame), yaw (rad), linear (m/s), angular (rad/s).
    cmd : DataFrame
        t (s), linear (m/s), angular (rad/s).
    source : str
        Where they came from: the bag folder's or the CSV's file name.
    """

    odom: pd.DataFrame
    cmd: pd.DataFrame
    source: str


def phase_times(events: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """First ``t_mono`` of each phase, s; ``start`` falls back to ``trial_start``."""
    times: dict[str, float] = {}
    for e in events:
        if e.get("kind") == "phase" and e.get("name") not in times:
            times[str(e["name"])] = float(e["t_mono"])
        elif e.get("kind") == "trial_start" and "trial_start" not in times:
            times["trial_start"] = float(e["t_mono"])
    if "start" not in times and "trial_start" in times:
        times["start"] = times["trial_start"]
    return times


def _bag_dir(run: ConditionRun) -> Any:
    if run.bag is None:
        return None
    if (run.bag / "metadata.yaml").exists():
        return run.bag
    recovered = run.bag.with_name(run.bag.name + "-recovered")
    return recovered if (recovered / "metadata.yaml").exists() else run.bag


def _to_room(odom: pd.DataFrame, room: RoomLike) -> pd.DataFrame:
    if odom.empty:
        return odom
    first = odom.iloc[0]
    if math.hypot(first["x"] - room.start[0], first["y"] - room.start[1]) <= room.start_radius:
        return odom
    origin = Pose2D(float(first["x"]), float(first["y"]), float(first["yaw"]))
    poses = [room.locate(Pose2D(*p), origin) for p in odom[["x", "y", "yaw"]].itertuples(index=False, name=None)]
    out = odom.copy()
    out[["x", "y", "yaw"]] = np.array([(p[0], p[1], p[2]) for p in poses], dtype=float)
    return out


def run_trace(run: ConditionRun, room: RoomLike) -> Trace:
    """The run's odometry (in the room frame) and commands: bag first, else the CSV.

    Raises
    ------
    StudyDataError
        Neither a readable bag nor a trajectory CSV with poses exists.
    """
    bag = _bag_dir(run)
    if bag is not None:
        try:
            start = next((e for e in run.events if e.get("kind") == "trial_start"), {})
            streams = read_bag(bag, int(start.get("clock_offset_ns", 0)))
            return Trace(_to_room(streams.odom, room), streams.cmd, bag.name)
        except StudyDataError as exc:
            log.warning("%s; using the trajectory CSV", exc)
    traj = run.trajectory
    if traj is None:
        raise StudyDataError(f"{run.folder}: neither a readable bag nor a trajectory CSV")
    poses = traj.dropna(subset=["x", "y", "yaw"])
    poses = poses[poses[["x", "y", "yaw"]].diff().abs().sum(axis=1).ne(0) | (poses.index == poses.index[0])]
    odom = poses[["t", "x", "y", "yaw", "linear", "angular"]].astype(float).reset_index(drop=True)
    cmd = traj[["t", "cmd_linear", "cmd_angular"]].rename(columns={"cmd_linear": "linear", "cmd_angular": "angular"})
    return Trace(
        odom, cmd.astype(float).reset_index(drop=True), f"{run.participant_id}_cond-{run.condition}_trajectory.csv"
    )


def _motion_class(linear: NDArray[np.floating], angular: NDArray[np.floating]) -> NDArray[np.int_]:
    """0 for zero; otherwise a code per (sign of linear, sign of angular)."""
    sl = np.where(np.abs(linear) > _COMMAND_EPS, np.sign(linear), 0).astype(int)
    sa = np.where(np.abs(angular) > _COMMAND_EPS, np.sign(angular), 0).astype(int)
    codes: NDArray[np.signedinteger] = (sl + 1) * 3 + (sa + 1) - 4  # (0, 0) -> 0
    return codes


def count_commands(linear: Sequence[float], angular: Sequence[float]) -> tuple[int, int]:
    """Number of motion commands and of stops in a command sequence.

    Parameters
    ----------
    linear, angular : sequence of float, shape (n,)
        Commanded speeds in time order, m/s and rad/s (every tick, or changes only).

    Returns
    -------
    n_commands : int
        Changes of the motion class to a moving class (the first command counts
        when it moves).
    n_stops : int
        Changes from a moving class to zero.
    """
    cls = _motion_class(np.asarray(linear, dtype=float), np.asarray(angular, dtype=float))
    if cls.size == 0:
        return 0, 0
    prev = np.concatenate([[0], cls[:-1]])
    changed = cls != prev
    return int(np.sum(changed & (cls != 0))), int(np.sum(changed & (cls == 0)))


def clearance_episodes(clearance: Sequence[float], near_miss_m: float) -> tuple[int, int]:
    """Collision and near-miss episodes in a clearance series.

    Returns
    -------
    n_collisions : int
        Runs of consecutive samples with clearance <= 0.
    n_near_misses : int
        Runs with clearance < ``near_miss_m`` that contain no collision sample.
    """
    c = np.asarray(clearance, dtype=float)
    close = c < near_miss_m
    n_coll = n_near = 0
    i = 0
    while i < c.size:
        if not close[i]:
            i += 1
            continue
        j = i
        while j < c.size and close[j]:
            j += 1
        episode = c[i:j]
        touched = episode <= 0.0
        if touched.any():
            # count every separate touch within the close episode
            n_coll += int(np.sum(touched & ~np.concatenate([[False], touched[:-1]])))
        else:
            n_near += 1
        i = j
    return n_coll, n_near


def _path_length(odom: pd.DataFrame) -> float:
    xy = odom[["x", "y"]].to_numpy(dtype=float)
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0


def _time_stopped(odom: pd.DataFrame, exclude: tuple[float, float] | None) -> float:
    if len(odom) < 2:
        return 0.0
    t = odom["t"].to_numpy(dtype=float)
    dt = np.diff(t)
    still = (np.abs(odom["linear"].to_numpy(dtype=float)) < STOPPED_LINEAR) & (
        np.abs(odom["angular"].to_numpy(dtype=float)) < STOPPED_ANGULAR
    )
    left = t[:-1]
    keep = np.ones(dt.size, dtype=bool)
    if exclude is not None:
        # bag stamps are integer ns: allow a microsecond at the phase boundaries
        keep = (left < exclude[0] - 1e-6) | (left >= exclude[1] - 1e-6)
    return float(np.sum(dt[still[:-1] & keep]))


def run_metrics(run: ConditionRun, room: RoomLike, trace: Trace | None = None) -> dict[str, Any]:
    """All task metrics of one finished run (see the module docstring).

    ``trace`` is the run's :func:`run_trace`, read here when not given.

    Returns
    -------
    dict
        participant_id, condition, end_reason, source, then the keys of :data:`METRICS`,
        and n_collision_events / n_near_miss_events (logged live by the study).
    """
    times = phase_times(run.events)
    nan = float("nan")
    t0 = times.get("start", float(run.events[0]["t_mono"]))
    t_end = times.get("returned", float(run.events[-1]["t_mono"]))

    def span(a: str, b: str) -> float:
        return times[b] - times[a] if a in times and b in times else nan

    trace = run_trace(run, room) if trace is None else trace
    odom = trace.odom[(trace.odom["t"] >= t0 - 1e-9) & (trace.odom["t"] <= t_end + 1e-9)]
    command_events = [e for e in run.events if e.get("kind") == "command"]
    if command_events:
        lin = [float(e["linear"]) for e in command_events if t0 - 1e-9 <= e["t_mono"] <= t_end + 1e-9]
        ang = [float(e["angular"]) for e in command_events if t0 - 1e-9 <= e["t_mono"] <= t_end + 1e-9]
    else:
        cmd = trace.cmd[(trace.cmd["t"] >= t0 - 1e-9) & (trace.cmd["t"] <= t_end + 1e-9)]
        lin, ang = cmd["linear"].tolist(), cmd["angular"].tolist()
    n_commands, n_stops = count_commands(lin, ang)
    clearance = [room.clearance(p) for p in odom[["x", "y", "yaw"]].itertuples(index=False, name=None)]
    n_coll, n_near = clearance_episodes(clearance, room.near_miss_m)
    pickup = (
        (times["reached_table"], times["picked_bottle"]) if {"reached_table", "picked_bottle"} <= times.keys() else None
    )
    kinds = [e.get("kind") for e in run.events]
    return {
        "participant_id": run.participant_id,
        "condition": run.condition,
        "end_reason": run.end_reason,
        "source": trace.source,
        "time_total_s": span("start", "returned"),
        "time_outbound_s": span("start", "reached_table"),
        "time_pickup_s": span("reached_table", "picked_bottle"),
        "time_return_s": span("picked_bottle", "returned"),
        "path_length_m": _path_length(odom),
        "time_stopped_s": _time_stopped(odom, pickup),
        "n_commands": n_commands,
        "n_stops": n_stops,
        "n_collisions": n_coll,
        "n_near_misses": n_near,
        "min_clearance_m": float(min(clearance)) if clearance else nan,
        "n_collision_events": kinds.count("collision"),
        "n_near_miss_events": kinds.count("near_miss"),
    }


def task_metrics(
    study: Study, room: RoomLike, traces: Mapping[tuple[str, str], Trace] | None = None
) -> pd.DataFrame:
    """One row of :func:`run_metrics` per finished run, in participant and condition order.

    ``traces`` are those of :func:`load_traces` (read here when not given).
    """
    traces = load_traces(study, room) if traces is None else traces
    rows = []
    for pid in study.participant_ids:
        for condition in study.conditions:
            run = study.run(pid, condition)
            if run is not None and run.finished:
                rows.append(run_metrics(run, room, traces.get((pid, condition))))
    columns = [
        "participant_id",
        "condition",
        "end_reason",
        "source",
        *METRICS,
        "n_collision_events",
        "n_near_miss_events",
    ]
    return pd.DataFrame(rows, columns=columns)


def load_traces(study: Study, room: RoomLike) -> dict[tuple[str, str], Trace]:
    """The :func:`run_trace` of every finished run, keyed by (participant, condition)."""
    return {(r.participant_id, r.condition): run_trace(r, room) for r in study.runs if r.finished}
