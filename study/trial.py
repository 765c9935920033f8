"""The trial loop: one condition's navigation task at a fixed control rate (20 Hz).

:func:`run_trial` calls one function per step each tick, in this order, on a
:class:`TrialState` it carries from tick to tick:

1. :func:`act`: the simulated participant acts (and marks the phases it reaches);
2. :func:`take_frames`: new tactile frames reach the controller, the bag and the link's telemetry;
3. :func:`drive`: the controller is polled, its velocity sent through the link's safety gate, odometry read;
4. :func:`show_decoder`: the decoder's state for the console, a new intent to the telemetry;
5. :func:`record`: the command, odometry and the trajectory row;
6. :func:`room_phases`: the simulated room marks ``reached_table`` and ``returned``;
7. :func:`console`: the experimenter console shows the tick and its keys act (e-stop, phases, abort);
8. :func:`end_or_flush`, :func:`advance`: timeout, a periodic flush to disk, the next tick.

The trial ends when the robot is back at the start after the bottle
(``returned``), at the protocol's timeout, on an abort key, or on a fault it
cannot continue after. What the loop uses of the link, the controller and the
console is declared as Protocols: :class:`~interfaces.types.RobotLink`
(:class:`~interfaces.types.SimulatedLink`, :class:`~interfaces.types.RunstopLink`),
:class:`~interfaces.types.TactileInput`, :class:`~study.live.LiveView`.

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
from interfaces.stretch.room import Room
from interfaces.types import (
    Controller,
    Intent,
    OdometrySample,
    Pose2D,
    RobotLink,
    RunstopLink,
    SimulatedLink,
    TactileFrame,
    TactileInput,
    Velocity,
)
from study.bag import BagRecorder
from study.live import ConsoleAction, LiveSnapshot, LiveView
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
    "TrialState",
    "TrialStream",
    "act",
    "advance",
    "begin_trial",
    "console",
    "drive",
    "end_or_flush",
    "finish_trial",
    "mark_phase",
    "open_trajectory",
    "record",
    "room_phases",
    "run_trial",
    "show_decoder",
    "take_frames",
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


@dataclass
class TrialSetup:
    """Everything one trial needs.

    Attributes
    ----------
    participant_id, condition : str
    controller : Controller
        Polled every tick; started and stopped by :func:`run_trial`. With a
        ``feed`` it must also be a :class:`~interfaces.types.TactileInput`.
    link : RobotLink
        Velocities go out through its safety gate.
    clock : Clock
        The trial clock. A :class:`ManualClock` is advanced by the loop
        (``link.step(dt)`` on a :class:`~interfaces.types.SimulatedLink`),
        otherwise real time is used.
    phases : sequence of str
        The protocol's ``[task].phases``.
    timeout_s : float
        Trial timeout, s.
    rate_hz : float
        Control rate, Hz.
    room : Room, optional
        Maps odometry to the room and marks
        ``reached_table`` / ``returned`` itself when ``auto_phases``.
    odom_origin : Pose2D, optional
        The odometry pose while the robot stood at the room's start; default:
        the first odometry sample of the trial (the robot starts at the start).
    auto_phases : bool
        Let the room mark phases (simulated robot); otherwise keys only.
    feed : FrameFeed, optional
        Tactile frames (tactile condition), handed to the controller's ``feed``.
    actor : TrialActor, optional
        The simulated participant.
    console : LiveView, optional
        The experimenter console (``update(snapshot) -> console events``).
    pace : float or None
        With a ManualClock: None runs as fast as possible, ``k`` sleeps so the
        trial runs ``k`` times faster than real time.
    simulated : bool
        Marks the data as simulated.
    dry_run : bool
        Marks the trial as part of a dry run (``tacnav session --dry-run``).
    """

    participant_id: str
    condition: str
    controller: Controller
    link: RobotLink
    clock: Clock
    phases: Sequence[str] = ("start", "reached_table", "picked_bottle", "returned")
    timeout_s: float = 300.0
    rate_hz: float = 20.0
    room: Room | None = None
    odom_origin: Pose2D | None = None
    auto_phases: bool = False
    feed: FrameFeed | None = None
    actor: TrialActor | None = None
    console: LiveView | None = None
    pace: float | None = None
    simulated: bool = False
    dry_run: bool = False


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


@dataclass
class TrialState:
    """What the trial loop carries from one tick to the next.

    Attributes
    ----------
    t0 : float
        Trial clock at the start, s.
    wall_start : float
        ``time.monotonic()`` at the start: the real-time grid (and a replay's pace) count from it, s.
    phase : str
        The last phase marked.
    phase_times : dict of str to float
        Phase -> time since the start it was marked, s.
    outcome : TrialOutcome
        Counts so far (``n_commands``, ``faults``, ``path_m``); completed by :func:`run_trial`.
    reason : str or None
        Why the trial ends ("returned", "timeout", "aborted", "fault"); None while it runs.
    """

    t0: float
    wall_start: float
    phase: str
    phase_times: dict[str, float]
    outcome: TrialOutcome = field(default_factory=lambda: TrialOutcome(reason="", duration_s=0.0))
    reason: str | None = None
    origin: Pose2D | None = None  # odometry pose at the room's start
    odom: OdometrySample | None = None  # latest odometry read (kept while the link is down)
    last_odom_t: float | None = None
    pose: Pose2D | None = None  # room pose (odometry pose without a room)
    trail: deque[Pose2D] = field(default_factory=lambda: deque(maxlen=_TRAIL))
    taxels: NDArray[np.float64] = field(default_factory=lambda: np.zeros((11, 5)))
    last_cmd: Velocity | None = None  # last command logged as an event
    published_intent: Intent | None = None  # last intent sent to the link's telemetry
    sensor_down_since: float | None = None
    next_reconnect: float = 0.0
    link_down: bool = False
    next_flush: float = 0.0
    estop: bool = False  # the console's emergency stop was pressed
    runstop_calls: list[threading.Thread] = field(default_factory=list)  # the robot's /runstop, pressed by it


def run_trial(setup: TrialSetup, rec: TrialRecorder) -> TrialOutcome:
    """Run one trial to its end; every record goes through ``rec``.

    Each tick calls the steps below in this order; a :class:`DeviceError` the
    steps do not handle ends the trial with reason "fault". On any exit the
    controller is stopped and zero is sent.

    Returns
    -------
    TrialOutcome
        ``reason`` in {"returned", "timeout", "aborted", "fault"}.

    Raises
    ------
    TypeError
        With a frame feed but a controller that takes no frames (not a :class:`TactileInput`).
    """
    tactile = _tactile_input(setup)
    state = begin_trial(setup, rec)
    setup.controller.start()
    try:
        while state.reason is None:
            now = setup.clock.now()
            act(setup, state, rec, now)
            take_frames(setup, state, rec, tactile, now)
            sent = drive(setup, state, rec, now)
            show_decoder(setup, state, rec, tactile)
            record(setup, state, rec, now, sent)
            room_phases(setup, state, rec)
            console(setup, state, rec, now, sent)
            end_or_flush(setup, state, rec, now)
            if state.reason is None:
                advance(setup, state, now - state.t0)
    except DeviceError as exc:
        state.outcome.faults += 1
        rec("fault", reason=type(exc).__name__, detail=str(exc))
        state.reason = "fault"
    finally:
        _halt(setup)
    return finish_trial(setup, state, rec)


def _tactile_input(setup: TrialSetup) -> TactileInput | None:
    """The controller as the frames' destination, when the trial has a frame feed."""
    if setup.feed is None:
        return None
    if not isinstance(setup.controller, TactileInput):
        raise TypeError(
            f"controller {setup.controller!r} takes no tactile frames; with a frame feed the trial needs a "
            "TactileInput (feed, last_raw, buffer), e.g. interfaces.tactile.controller.TactileController"
        )
    return setup.controller


def begin_trial(setup: TrialSetup, rec: TrialRecorder) -> TrialState:
    """Fix the time base, log ``trial_start`` and the first phase, and return the loop's state."""
    t0 = setup.clock.now()
    wall_start = time.monotonic()  # with t0: the loop paces itself from here (see advance)
    time_base = rec.begin(setup.clock)
    rec("trial_start", condition=setup.condition, participant_id=setup.participant_id,
        simulated=setup.simulated or setup.dry_run, dry_run=setup.dry_run, **time_base.record())
    first = setup.phases[0]
    rec("phase", name=first, source="trial")
    rec.boundary()  # schemas and channels on disk from the first moment
    return TrialState(t0=t0, wall_start=wall_start, phase=first, phase_times={first: 0.0},
                      origin=setup.odom_origin, next_flush=t0 + _FLUSH_EVERY_S)


def mark_phase(setup: TrialSetup, state: TrialState, rec: TrialRecorder, name: str, source: str) -> None:
    """Mark phase ``name`` (from ``source``: "participant", "room", "key"), once, if the protocol has it."""
    if name in state.phase_times or name not in setup.phases:
        return
    state.phase = name
    state.phase_times[name] = setup.clock.now() - state.t0
    rec("phase", name=name, source=source)
    rec.bag.boundary()
    rec.trajectory.sync()


def act(setup: TrialSetup, state: TrialState, rec: TrialRecorder, now: float) -> None:
    """The simulated participant acts and marks the phases it reaches itself."""
    if setup.actor is not None:
        for name in setup.actor.act(now, state.pose, state.phase):
            mark_phase(setup, state, rec, name, "participant")


def take_frames(
    setup: TrialSetup, state: TrialState, rec: TrialRecorder, tactile: TactileInput | None, now: float
) -> None:
    """New tactile frames to the controller, the recorder and the link; an unplug stops the robot.

    While the sensor is away (``SensorError``), :func:`drive` sends zero and
    the feed is asked to reconnect every :data:`_RECONNECT_EVERY_S`.
    """
    if setup.feed is None or tactile is None:
        return
    if state.sensor_down_since is None:
        try:
            for frame in setup.feed.frames(now):
                tactile.feed(frame)
                rec.tactile(frame)
                setup.link.publish_tactile(frame)
                state.taxels = np.asarray(frame.taxels, dtype=np.float64)
        except SensorError as exc:
            state.sensor_down_since = now
            state.next_reconnect = now + _RECONNECT_EVERY_S
            state.outcome.faults += 1
            rec("fault", reason="sensor_disconnected", detail=str(exc))
            log.warning("tactile sensor lost: %s (robot stopped; retrying)", exc)
    elif now >= state.next_reconnect:
        state.next_reconnect = now + _RECONNECT_EVERY_S
        if setup.feed.reconnect(now):
            rec("fault", reason="sensor_reconnected", detail=f"after {now - state.sensor_down_since:.1f} s")
            state.sensor_down_since = None


def drive(setup: TrialSetup, state: TrialState, rec: TrialRecorder, now: float) -> Velocity:
    """Poll the controller, send through the link's gate, read odometry; return what left the gate.

    Zero is sent while the tactile sensor is away. A lost link
    (``RobotLinkError``) is one ``fault`` event ``link_lost`` and one more
    ``link_restored`` once sending works again; the trial goes on meanwhile.
    """
    wanted = setup.controller.poll(now)
    if state.sensor_down_since is not None:
        wanted = Velocity.ZERO
    try:
        setup.link.send(wanted)
        state.odom = setup.link.latest_odometry()
        if state.link_down:
            state.link_down = False
            rec("fault", reason="link_restored", detail="")
    except RobotLinkError as exc:
        if not state.link_down:
            state.link_down = True
            state.outcome.faults += 1
            rec("fault", reason="link_lost", detail=str(exc))
            log.warning("robot link lost: %s", exc)
    return setup.link.output


def show_decoder(setup: TrialSetup, state: TrialState, rec: TrialRecorder, tactile: TactileInput | None) -> None:
    """The decoder's raw prediction and buffer for the console; a newly emitted intent to the link's telemetry."""
    if tactile is not None:
        if tactile.last_raw is not None:
            rec.raw = tactile.last_raw
        rec.buffer = tactile.buffer
    if rec.intent is not state.published_intent:
        state.published_intent = rec.intent
        if rec.intent is not None:
            setup.link.publish_intent(rec.intent)  # lab tools can watch /tacnav/intent live


def record(setup: TrialSetup, state: TrialState, rec: TrialRecorder, now: float, sent: Velocity) -> None:
    """The command (bag; an event when it changed), new odometry (bag, room pose, path) and the trajectory row."""
    rec.command(now, sent)
    if state.last_cmd is None or (sent.linear, sent.angular) != (state.last_cmd.linear, state.last_cmd.angular):
        rec("command", linear=sent.linear, angular=sent.angular, source=setup.condition)
        state.outcome.n_commands += 1
        state.last_cmd = sent
    odom = state.odom
    if odom is not None and odom.t != state.last_odom_t:
        state.last_odom_t = odom.t
        rec.odometry(now, odom)
        if state.origin is None:
            state.origin = odom.pose
        pose = setup.room.locate(odom.pose, state.origin) if setup.room is not None else odom.pose
        if state.pose is not None:
            state.outcome.path_m += math.hypot(pose.x - state.pose.x, pose.y - state.pose.y)
        state.pose = pose
        state.trail.append(pose)
    at = state.pose
    rec.append_trajectory({
        "t": now,
        "x": None if at is None else at.x,
        "y": None if at is None else at.y,
        "yaw": None if at is None else at.yaw,
        "linear": None if odom is None else odom.linear,
        "angular": None if odom is None else odom.angular,
        "cmd_linear": sent.linear,
        "cmd_angular": sent.angular,
        "intent": None if rec.intent is None else rec.intent.value,
        "phase": state.phase,
    })


def room_phases(setup: TrialSetup, state: TrialState, rec: TrialRecorder) -> None:
    """With ``auto_phases``, the room marks ``reached_table`` and ``returned``; ``returned`` ends the trial."""
    room, pose = setup.room, state.pose
    if setup.auto_phases and room is not None and pose is not None:
        if "reached_table" not in state.phase_times and room.at_table(pose):
            mark_phase(setup, state, rec, "reached_table", "room")
        elif "picked_bottle" in state.phase_times and room.in_start(pose):
            mark_phase(setup, state, rec, "returned", "room")
    if "returned" in state.phase_times:
        state.reason = "returned"


def console(setup: TrialSetup, state: TrialState, rec: TrialRecorder, now: float, sent: Velocity) -> None:
    """Show this tick on the console and act on the experimenter's keys (e-stop, phase, abort)."""
    if setup.console is None:
        return
    snapshot = LiveSnapshot(
        elapsed_s=now - state.t0,
        phase=state.phase,
        condition=setup.condition,
        participant_id=setup.participant_id,
        taxels=state.taxels,
        raw_intent=rec.raw,
        emitted_intent=rec.intent,
        buffer=rec.buffer,
        commanded=sent,
        measured=state.odom,
        trail=tuple(state.trail),
        estop=state.estop or setup.link.estopped,
        simulated=setup.simulated,
    )
    for event in setup.console.update(snapshot):
        if event.kind is ConsoleAction.ESTOP:
            state.estop = True
            state.runstop_calls += _estop(setup.link, rec)
        elif event.kind is ConsoleAction.PHASE and event.value:
            mark_phase(setup, state, rec, event.value, "key")
            if event.value == "returned":
                state.reason = "returned"
        elif event.kind is ConsoleAction.ABORT:
            state.reason = "aborted"


def end_or_flush(setup: TrialSetup, state: TrialState, rec: TrialRecorder, now: float) -> None:
    """End the trial at its timeout; put everything on disk every :data:`_FLUSH_EVERY_S` of trial time."""
    if state.reason is None and now - state.t0 >= setup.timeout_s:
        state.reason = "timeout"
    if now >= state.next_flush:
        state.next_flush = now + _FLUSH_EVERY_S
        rec.boundary()


def _halt(setup: TrialSetup) -> None:
    """Stop the controller and send zero, whatever happened."""
    try:
        setup.controller.stop()
    finally:
        try:
            setup.link.send(Velocity.ZERO)
        except DeviceError:
            pass


def finish_trial(setup: TrialSetup, state: TrialState, rec: TrialRecorder) -> TrialOutcome:
    """Complete the outcome, wait for the runstop answers, log ``trial_end`` and put it all on disk."""
    outcome = state.outcome
    outcome.reason = state.reason or "aborted"
    outcome.duration_s = setup.clock.now() - state.t0
    outcome.phases = state.phase_times
    outcome.collisions = rec.counts.get("collision", 0)
    outcome.near_misses = rec.counts.get("near_miss", 0)
    for call in state.runstop_calls:  # their answers belong to this trial's log
        call.join(timeout=2 * _RUNSTOP_TIMEOUT_S)
    rec("trial_end", reason=outcome.reason, duration_s=outcome.duration_s)
    rec.boundary()
    return outcome


def _estop(link: RobotLink, rec: TrialRecorder) -> list[threading.Thread]:
    """Latch the link's gate; on a :class:`RunstopLink` also press the robot's runstop (off this thread)."""
    link.estop("console")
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


def advance(setup: TrialSetup, state: TrialState, elapsed: float) -> None:
    """Wait for the next tick: step simulated time (a replay's ``pace`` too), or keep to the real-time grid.

    ``elapsed`` is this tick's time since the start, s.
    """
    dt = 1.0 / setup.rate_hz
    clock = setup.clock
    if isinstance(clock, ManualClock):
        if isinstance(setup.link, SimulatedLink):
            setup.link.step(dt)
        else:
            clock.advance(dt)
        if setup.pace:
            lag = (elapsed + dt) / setup.pace - (time.monotonic() - state.wall_start)
            if lag > 0:
                time.sleep(lag)  # pacing a faster-than-real-time replay, not waiting on an event
    else:
        # The next point of the grid wall_start + k * dt: a late wake-up shortens the next wait
        # instead of delaying every later tick; a tick more than a period late skips a point.
        ticks = math.floor(elapsed / dt + 1e-9) + 1
        remaining = state.wall_start + ticks * dt - time.monotonic()
        if remaining > 0:
            time.sleep(remaining)  # the control rate's period
