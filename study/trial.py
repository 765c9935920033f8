"""The trial loop: one condition's navigation task at a fixed control rate (20 Hz).

Each tick, in this order: the experimenter's console keys (or the simulated
participant) act; new tactile frames reach the controller and the bag; the
controller is polled and its velocity sent through the robot link's safety
gate; odometry is read; phases are marked (keys, or the simulated room); the
command, odometry, intent and every event are recorded. The trial ends when
the robot is back at the start after the bottle (``returned``), at the
protocol's timeout, on an abort key, or on a fault it cannot continue after.

A tactile sensor that is unplugged (``SensorError`` from the frame feed) stops
the robot at once (zero through the gate while it is away), is logged as a
``fault`` event, and is retried every second; the trial continues after it
comes back. A lost robot link is logged the same way and retried each tick.

The console's emergency stop (SPACE) latches the link's safety gate and, on a
link that can (``RunstopLink``: ``dds``, ``ros2``), also presses the robot's
own ``/runstop``; whether that succeeded is logged (``safety`` event
``runstop_requested``). A runstop pressed on the robot latches the gate too.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from interfaces.clock import Clock, ManualClock
from interfaces.errors import DeviceError, RobotLinkError, SensorError
from interfaces.types import Controller, Intent, OdometrySample, Pose2D, RobotLink, RunstopLink, TactileFrame, Velocity
from study.bag import BagRecorder
from study.live import LiveSnapshot
from study.storage import EventLog, TsvAppender
from study.timebase import TimeBase

__all__ = [
    "TRAJECTORY_COLUMNS",
    "FrameFeed",
    "StreamFactory",
    "TrialActor",
    "TrialOutcome",
    "TrialRecorder",
    "TrialSetup",
    "TrialStream",
    "open_trajectory",
    "run_trial",
]

log = logging.getLogger(__name__)

TRAJECTORY_COLUMNS = (
    "t", "t_wall", "x", "y", "yaw", "linear", "angular", "cmd_linear", "cmd_angular", "intent", "phase",
)
#: ``t`` (trial clock) at full precision at any uptime, ``t_wall`` (epoch s) to the microsecond.
TRAJECTORY_FORMATS: dict[str, Callable[[float], str]] = {"t": repr, "t_wall": lambda v: f"{v:.6f}"}
_FLUSH_EVERY_S = 5.0  # bag chunk + fsync at least this often, trial time
_RECONNECT_EVERY_S = 1.0
_RUNSTOP_TIMEOUT_S = 1.0
_TRAIL = 600


class FrameFeed(Protocol):
    """Tactile frames for the trial loop, without blocking it.

    ``frames(now)`` returns the frames that arrived up to ``now`` (oldest
    first) and raises :class:`~interfaces.errors.SensorError` when the sensor
    is gone; ``reconnect(now)`` tries to get it back (True on success).
    """

    def frames(self, now: float) -> list[TactileFrame]: ...

    def reconnect(self, now: float) -> bool: ...

    def close(self) -> None: ...


class TrialActor(Protocol):
    """Whoever acts on the controller each tick when no person does: the simulated participant.

    ``act(now, pose, phase)`` gets the robot's room pose (or None) and the last
    phase, does what a participant would (grip, move the stick, speak) and
    returns phases it marks itself (``picked_bottle`` after the pickup).
    """

    def act(self, now: float, pose: Pose2D | None, phase: str) -> list[str]: ...


class TrialStream(Protocol):
    """Something else that records a trial as it runs (LabStreamingLayer outlets: ``interfaces.lsl``).

    The :class:`TrialRecorder` hands it every event and every command,
    odometry sample and tactile frame it records, stamped on the trial clock
    (s). ``opened_event()`` is the event the recorder logs right after
    ``trial_start`` (its clock offsets).
    """

    def opened_event(self) -> tuple[str, dict[str, Any]]: ...

    def event(self, t: float, kind: str, fields: Mapping[str, Any]) -> None: ...

    def command(self, t: float, velocity: Velocity) -> None: ...

    def odometry(self, t: float, odom: OdometrySample) -> None: ...

    def tactile(self, t: float, taxels: NDArray[np.floating]) -> None: ...

    def close(self) -> None: ...


#: ``open(participant_id, condition, trial_clock)`` -> a trial's stream (attached to its recorder).
StreamFactory = Callable[[str, str, Clock], TrialStream]


class ConsoleLike(Protocol):
    def update(self, snapshot: LiveSnapshot) -> Sequence[Any]: ...


@dataclass
class TrialSetup:
    """Everything one trial needs.

    Attributes
    ----------
    participant_id, condition : str
    controller : Controller
        Polled every tick; started and stopped by :func:`run_trial`.
    link : RobotLink
        Velocities go out through its safety gate (``link.gate`` when it has one).
    clock : Clock
        The trial clock. A :class:`ManualClock` is advanced by the loop
        (``link.step(dt)`` when the link has it), otherwise real time is used.
    phases : sequence of str
        The protocol's ``[task].phases``.
    timeout_s : float
        Trial timeout, s.
    rate_hz : float
        Control rate, Hz.
    room : object, optional
        ``interfaces.stretch.room.Room``: maps odometry to the room and marks
        ``reached_table`` / ``returned`` itself when ``auto_phases``.
    odom_origin : Pose2D, optional
        The odometry pose while the robot stood at the room's start; default:
        the first odometry sample of the trial (the robot starts at the start).
    auto_phases : bool
        Let the room mark phases (simulated robot); otherwise keys only.
    feed : FrameFeed, optional
        Tactile frames (tactile condition).
    actor : TrialActor, optional
        The simulated participant.
    console : ConsoleLike, optional
        The experimenter console (``update(snapshot) -> events``).
    pace : float or None
        With a ManualClock: None runs as fast as possible, ``k`` sleeps so the
        trial runs ``k`` times faster than real time.
    simulated : bool
        Marks the data as simulated.
    dry_run : bool
        Marks the trial as part of a dry run (``tacnav session --dry-run``).
    feed_frame : callable, optional
        How a frame reaches the controller (default: ``controller.feed``,
        ``controller.push`` or ``controller.on_frame``, whichever exists).
    """

    participant_id: str
    condition: str
    controller: Controller
    link: RobotLink
    clock: Clock
    phases: Sequence[str] = ("start", "reached_table", "picked_bottle", "returned")
    timeout_s: float = 300.0
    rate_hz: float = 20.0
    room: Any = None
    odom_origin: Pose2D | None = None
    auto_phases: bool = False
    feed: FrameFeed | None = None
    actor: TrialActor | None = None
    console: ConsoleLike | None = None
    pace: float | None = None
    simulated: bool = False
    dry_run: bool = False
    feed_frame: Callable[[TactileFrame], Any] | None = None


@dataclass
class TrialOutcome:
    """How a trial ended and a few counts (the full record is on disk)."""

    reason: str
    duration_s: float
    phases: dict[str, float] = field(default_factory=dict)
    n_commands: int = 0
    collisions: int = 0
    near_misses: int = 0
    faults: int = 0
    path_m: float = 0.0


def open_trajectory(path: Path) -> TsvAppender:
    """The trajectory table of a condition (:data:`TRAJECTORY_COLUMNS`, full-precision times)."""
    return TsvAppender(path, TRAJECTORY_COLUMNS, formats=TRAJECTORY_FORMATS)


class TrialRecorder:
    """The files of one condition: event log, bag, trajectory CSV; and any live streams.

    It is also the event sink handed to the controller and the link, so their
    events land in the log and the ``intent`` ones also in the bag. Commands,
    odometry and tactile frames go to the bag and to every attached
    :class:`TrialStream` (:meth:`attach`). :meth:`begin` fixes the trial's one
    time base (``study.timebase``) for the log, the bag and the trajectory.
    """

    def __init__(self, events: EventLog, bag: BagRecorder, trajectory: TsvAppender) -> None:
        self.events, self.bag, self.trajectory = events, bag, trajectory
        self.streams: list[TrialStream] = []
        self._unannounced: list[TrialStream] = []
        self.time_base: TimeBase | None = None
        self._robot_states: deque[tuple[str | None, bool | None]] = deque()
        self.intent: Intent | None = None  # last emitted
        self.raw: Intent | None = None
        self.buffer: tuple[Intent, ...] = ()
        self.counts: dict[str, int] = {}

    def attach(self, stream: TrialStream) -> None:
        """Also send everything from now on to ``stream``; its ``opened_event`` is logged after ``trial_start``."""
        self.streams.append(stream)
        self._unannounced.append(stream)

    def __call__(self, kind: str, /, **fields: Any) -> None:
        self.events(kind, **fields)
        for stream in self.streams:
            stream.event(self.events.clock.now(), kind, fields)
        self.counts[kind] = self.counts.get(kind, 0) + 1
        if kind == "trial_start":  # the log opens with trial_start; the streams' clocks follow it
            while self._unannounced:
                opened_kind, opened = self._unannounced.pop(0).opened_event()
                self(opened_kind, **opened)
        if kind == "intent":
            emitted = fields.get("intent")
            raw = fields.get("raw")
            self.raw = Intent(raw) if raw is not None else self.raw
            if emitted is not None:
                self.intent = Intent(emitted)
                self._bag_intent(self.intent.value)
            buffer = fields.get("buffer")
            if buffer is not None:
                self.buffer = tuple(Intent(b) for b in buffer)
        elif kind == "voice_heard" and fields.get("command"):
            self._bag_intent(str(fields["command"]))
            self.intent = Intent(fields["command"]) if fields["command"] in Intent._value2member_map_ else None
        elif kind == "input" and fields.get("axes") is not None and self.time_base is not None:
            self.bag.write_joy(self.events.clock.now(), fields["axes"])  # the controller's poll: the loop's thread
        elif kind == "robot_state":  # from the link's middleware thread: into the bag on the loop's next tick
            self._robot_states.append((fields.get("mode"), fields.get("runstopped")))

    def _bag_intent(self, intent: str) -> None:
        if self.time_base is not None:  # before the trial starts nothing goes to the bag (the log has it)
            self.bag.write_intent(self.events.clock.now(), intent)

    def begin(self, clock: Clock) -> TimeBase:
        """Fix the trial's time base now (trial clock -> ROS time) for the events, the bag and the trajectory."""
        self.time_base = TimeBase.start(clock)
        self.events.time_base = self.time_base
        self.bag.set_time_base(self.time_base)
        return self.time_base

    def append_trajectory(self, row: dict[str, Any]) -> None:
        """One trajectory row; ``t_wall`` is filled from ``t`` through the time base."""
        if self.time_base is not None:
            row["t_wall"] = self.time_base.wall_s(row["t"])
        self.trajectory.append(row)

    def command(self, t: float, velocity: Velocity) -> None:
        """What left the safety gate at trial time ``t`` (s): the bag's ``/stretch/cmd_vel`` and the streams."""
        self.bag.write_command(t, velocity)
        for stream in self.streams:
            stream.command(t, velocity)
        while self._robot_states:
            mode, runstopped = self._robot_states.popleft()
            self.bag.write_robot_state(t, mode=mode, runstopped=runstopped)

    def odometry(self, t: float, odom: OdometrySample) -> None:
        """A new odometry sample, read at trial time ``t`` (s)."""
        self.bag.write_odometry(t, odom)
        for stream in self.streams:
            stream.odometry(t, odom)

    def tactile(self, frame: TactileFrame) -> None:
        """A tactile frame, at its own arrival time."""
        self.bag.write_tactile(frame.t, frame.taxels)
        for stream in self.streams:
            stream.tactile(frame.t, frame.taxels)

    def boundary(self) -> None:
        """A task boundary: everything so far to disk (events, bag chunk, trajectory)."""
        self.events.sync()
        self.bag.boundary()
        self.trajectory.sync()

    def close(self) -> None:
        try:
            for stream in self.streams:
                stream.close()
        finally:
            self.bag.close()
            self.trajectory.close()
            self.events.close()


def _frame_sink(controller: Any) -> Callable[[TactileFrame], Any]:
    for name in ("feed", "push", "on_frame"):
        method = getattr(controller, name, None)
        if callable(method):
            return method
    raise TypeError(f"controller {controller!r} takes no tactile frames (no feed/push/on_frame method)")


def _gate_output(link: Any, sent: Velocity) -> Velocity:
    gate = getattr(link, "gate", None)
    out = getattr(gate, "output", None)
    return out if isinstance(out, Velocity) else sent


def _latched(link: Any) -> bool:
    """True while the link's gate holds an emergency stop (the console's, or the robot's runstop)."""
    return bool(getattr(getattr(link, "gate", None), "estopped", False))


def _decoder_state(controller: Any, rec: TrialRecorder) -> None:
    """Pick up the raw prediction and the output filter's buffer from a tactile controller."""
    raw = getattr(controller, "last_raw", None)
    if isinstance(raw, Intent):
        rec.raw = raw
    buffer = getattr(controller, "buffer", None)
    if isinstance(buffer, tuple):
        rec.buffer = buffer


def run_trial(setup: TrialSetup, rec: TrialRecorder) -> TrialOutcome:
    """Run one trial to its end; every record goes through ``rec``.

    Returns
    -------
    TrialOutcome
        ``reason`` in {"returned", "timeout", "aborted", "fault"}.
    """
    s = setup
    clock = s.clock
    dt = 1.0 / s.rate_hz
    manual = isinstance(clock, ManualClock)
    feed_frame = s.feed_frame or (_frame_sink(s.controller) if s.feed is not None else None)
    t0 = clock.now()
    wall_start = time.monotonic()  # with t0: the loop paces itself from here (see _advance)
    time_base = rec.begin(clock)
    rec("trial_start", condition=s.condition, participant_id=s.participant_id, simulated=s.simulated or s.dry_run,
        dry_run=s.dry_run, **time_base.record())
    rec("phase", name=s.phases[0], source="trial")
    rec.boundary()  # schemas and channels on disk from the first moment
    phase_times = {s.phases[0]: 0.0}
    phase = s.phases[0]
    trail: deque[Pose2D] = deque(maxlen=_TRAIL)
    last_cmd: Velocity | None = None
    last_odom_t: float | None = None
    odom: OdometrySample | None = None
    pose: Pose2D | None = None
    origin = s.odom_origin
    prev_pose: Pose2D | None = None
    taxels = np.zeros((11, 5))
    sensor_down_since: float | None = None
    next_reconnect = 0.0
    link_down = False
    next_flush = t0 + _FLUSH_EVERY_S
    estop = False
    runstop_calls: list[threading.Thread] = []  # the robot's /runstop, pressed by the console e-stop
    reason: str | None = None
    outcome = TrialOutcome(reason="", duration_s=0.0)
    publish_intent = getattr(s.link, "publish_intent", None)
    publish_tactile = getattr(s.link, "publish_tactile", None)
    published_intent: Intent | None = None
    s.controller.start()

    def mark(name: str, source: str) -> None:
        nonlocal phase
        if name in phase_times or name not in s.phases:
            return
        phase = name
        phase_times[name] = clock.now() - t0
        rec("phase", name=name, source=source)
        rec.bag.boundary()
        rec.trajectory.sync()

    try:
        while reason is None:
            now = clock.now()
            elapsed = now - t0
            # 1. who acts: the simulated participant, the experimenter's keys
            if s.actor is not None:
                for name in s.actor.act(now, pose, phase):
                    mark(name, "participant")
            # 2. tactile frames
            if s.feed is not None and feed_frame is not None:
                if sensor_down_since is None:
                    try:
                        for frame in s.feed.frames(now):
                            feed_frame(frame)
                            rec.tactile(frame)
                            if publish_tactile is not None:
                                publish_tactile(frame)
                            taxels = frame.taxels
                    except SensorError as exc:
                        sensor_down_since = now
                        next_reconnect = now + _RECONNECT_EVERY_S
                        outcome.faults += 1
                        rec("fault", reason="sensor_disconnected", detail=str(exc))
                        log.warning("tactile sensor lost: %s (robot stopped; retrying)", exc)
                elif now >= next_reconnect:
                    next_reconnect = now + _RECONNECT_EVERY_S
                    if s.feed.reconnect(now):
                        rec("fault", reason="sensor_reconnected", detail=f"after {now - sensor_down_since:.1f} s")
                        sensor_down_since = None
            # 3. poll and send through the gate
            wanted = s.controller.poll(now)
            if sensor_down_since is not None:
                wanted = Velocity.ZERO
            try:
                s.link.send(wanted)
                odom = s.link.latest_odometry()
                if link_down:
                    link_down = False
                    rec("fault", reason="link_restored", detail="")
            except RobotLinkError as exc:
                if not link_down:
                    link_down = True
                    outcome.faults += 1
                    rec("fault", reason="link_lost", detail=str(exc))
                    log.warning("robot link lost: %s", exc)
            sent = _gate_output(s.link, wanted)
            _decoder_state(s.controller, rec)
            if rec.intent is not published_intent and publish_intent is not None:
                published_intent = rec.intent
                if rec.intent is not None:
                    publish_intent(rec.intent)  # lab tools can watch /tacnav/intent live
            # 4. record command and odometry
            rec.command(now, sent)
            if last_cmd is None or (sent.linear, sent.angular) != (last_cmd.linear, last_cmd.angular):
                rec("command", linear=sent.linear, angular=sent.angular, source=s.condition)
                outcome.n_commands += 1
                last_cmd = sent
            if odom is not None and odom.t != last_odom_t:
                last_odom_t = odom.t
                rec.odometry(now, odom)
                if origin is None:
                    origin = odom.pose
                pose = s.room.locate(odom.pose, origin) if s.room is not None else odom.pose
                if prev_pose is not None:
                    outcome.path_m += math.hypot(pose.x - prev_pose.x, pose.y - prev_pose.y)
                prev_pose = pose
                trail.append(pose)
            rec.append_trajectory(
                {
                    "t": now,
                    "x": None if pose is None else pose.x,
                    "y": None if pose is None else pose.y,
                    "yaw": None if pose is None else pose.yaw,
                    "linear": None if odom is None else odom.linear,
                    "angular": None if odom is None else odom.angular,
                    "cmd_linear": sent.linear,
                    "cmd_angular": sent.angular,
                    "intent": None if rec.intent is None else rec.intent.value,
                    "phase": phase,
                }
            )
            # 5. phases from the room (simulated robot)
            if s.auto_phases and s.room is not None and pose is not None:
                if "reached_table" not in phase_times and s.room.at_table(pose):
                    mark("reached_table", "room")
                elif "picked_bottle" in phase_times and s.room.in_start(pose):
                    mark("returned", "room")
            if "returned" in phase_times:
                reason = "returned"
            # 6. the console: draw, and act on the experimenter's keys
            if s.console is not None:
                snapshot = LiveSnapshot(
                    elapsed_s=elapsed,
                    phase=phase,
                    condition=s.condition,
                    participant_id=s.participant_id,
                    taxels=taxels,
                    raw_intent=rec.raw,
                    emitted_intent=rec.intent,
                    buffer=rec.buffer,
                    commanded=sent,
                    measured=odom,
                    trail=tuple(trail),
                    estop=estop or _latched(s.link),
                    simulated=s.simulated,
                )
                for event in s.console.update(snapshot):
                    kind, value = event[0], event[1]
                    if kind == "estop":
                        estop = True
                        runstop_calls += _estop(s.link, rec)
                    elif kind == "phase" and value:
                        mark(value, "key")
                        if value == "returned":
                            reason = "returned"
                    elif kind == "abort":
                        reason = "aborted"
            if reason is None and elapsed >= s.timeout_s:
                reason = "timeout"
            if now >= next_flush:
                next_flush = now + _FLUSH_EVERY_S
                rec.boundary()
            # 7. next tick
            if reason is None:
                _advance(s, clock, dt, manual, wall_start, elapsed)
    except DeviceError as exc:
        outcome.faults += 1
        rec("fault", reason=type(exc).__name__, detail=str(exc))
        reason = "fault"
    finally:
        try:
            s.controller.stop()
        finally:
            try:
                s.link.send(Velocity.ZERO)
            except DeviceError:
                pass
    outcome.reason = reason or "aborted"
    outcome.duration_s = clock.now() - t0
    outcome.phases = phase_times
    outcome.collisions = rec.counts.get("collision", 0)
    outcome.near_misses = rec.counts.get("near_miss", 0)
    for call in runstop_calls:  # their answers belong to this trial's log
        call.join(timeout=2 * _RUNSTOP_TIMEOUT_S)
    rec("trial_end", reason=outcome.reason, duration_s=outcome.duration_s)
    rec.boundary()
    return outcome


def _estop(link: Any, rec: TrialRecorder) -> list[threading.Thread]:
    stop = getattr(link, "estop", None) or getattr(getattr(link, "gate", None), "estop", None)
    if callable(stop):
        stop("console")
    else:  # a link without a latch: zero now, and the loop keeps sending the gate's zero
        link.send(Velocity.ZERO)
        rec("safety", reason="estop", detail="console (link has no latch)")
    if not isinstance(link, RunstopLink):
        return []
    # The robot's own runstop too, off the loop's thread (the gate already sends zero); the answer is logged.
    call = threading.Thread(target=_press_runstop, args=(link, rec), name="runstop", daemon=True)
    call.start()
    return [call]


def _press_runstop(link: RunstopLink, rec: TrialRecorder) -> None:
    success, message = link.request_runstop(True, timeout=_RUNSTOP_TIMEOUT_S)
    (log.warning if success else log.error)("robot runstop requested by the console e-stop: %s (%s)",
                                            "done" if success else "FAILED", message)
    rec("safety", reason="runstop_requested", success=success, detail=message)


def _advance(s: TrialSetup, clock: Clock, dt: float, manual: bool, wall_start: float, elapsed: float) -> None:
    if manual:
        step = getattr(s.link, "step", None)
        if callable(step):
            step(dt)
        else:
            clock.advance(dt)  # type: ignore[attr-defined]
        if s.pace:
            lag = (elapsed + dt) / s.pace - (time.monotonic() - wall_start)
            if lag > 0:
                time.sleep(lag)  # pacing a faster-than-real-time replay, not waiting on an event
    else:
        # The next point of the grid wall_start + k * dt: a late wake-up shortens the next wait
        # instead of delaying every later tick; a tick more than a period late skips a point.
        ticks = math.floor(elapsed / dt + 1e-9) + 1
        remaining = wall_start + ticks * dt - time.monotonic()
        if remaining > 0:
            time.sleep(remaining)  # the control rate's period
