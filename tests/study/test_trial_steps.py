"""Each step of the trial loop on its own (``study.trial``), on the real ``sim`` link and a manual clock.

``run_trial`` end to end is in test_trial.py; here every step function gets a
:class:`TrialState` from :func:`begin_trial` and is called alone.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from interfaces.clock import ManualClock
from interfaces.errors import SensorDisconnectedError
from interfaces.stretch import SimLink, open_robot_link
from interfaces.stretch.room import Room
from interfaces.types import Intent, Pose2D, RobotLink, SimulatedLink, TactileFrame, Velocity
from study.bag import BagRecorder, read_bag
from study.live import ConsoleAction, ConsoleEvent, LiveSnapshot
from study.protocol import load_protocol
from study.storage import EventLog, TsvAppender, read_events
from study.trial import (
    TRAJECTORY_COLUMNS,
    TrialRecorder,
    TrialSetup,
    TrialState,
    act,
    advance,
    begin_trial,
    console,
    drive,
    end_or_flush,
    finish_trial,
    mark_phase,
    record,
    room_phases,
    run_trial,
    show_decoder,
    take_frames,
)

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"
PROTOCOL = load_protocol(PILOT).raw


class Wanting:
    """A controller asking for a set velocity; a TactileInput whose decoder state the test sets."""

    def __init__(self, velocity: Velocity = Velocity.ZERO) -> None:
        self.velocity = velocity
        self.frames: list[TactileFrame] = []
        self.last_raw: Intent | None = None
        self.buffer: tuple[Intent, ...] = ()

    def start(self) -> None: ...

    def stop(self) -> None: ...

    def poll(self, now: float) -> Velocity:
        return self.velocity

    def feed(self, frame: TactileFrame) -> None:
        self.frames.append(frame)


class Joystickish:
    """A controller that takes no frames (not a TactileInput)."""

    def start(self) -> None: ...

    def stop(self) -> None: ...

    def poll(self, now: float) -> Velocity:
        return Velocity.ZERO


class Telemetry(SimLink):
    """The real sim link, remembering what it was asked to publish."""

    def __init__(self, *args, **kwargs) -> None:  # noqa: ANN002, ANN003
        super().__init__(*args, **kwargs)
        self.intents: list[Intent] = []
        self.tactile: list[TactileFrame] = []

    def publish_intent(self, intent: Intent) -> None:
        self.intents.append(intent)

    def publish_tactile(self, frame: TactileFrame) -> None:
        self.tactile.append(frame)


class Feed:
    """Frames at 50 Hz of the trial clock; ``unplugged`` raises as a lost sensor does, ``back`` lets it reconnect."""

    def __init__(self) -> None:
        self.next, self.unplugged, self.back, self.reconnects = 0.0, False, False, 0

    def frames(self, now: float) -> list[TactileFrame]:
        if self.unplugged:
            raise SensorDisconnectedError("/dev/ttyACM0 unplugged")
        out = []
        while self.next <= now + 1e-9:
            out.append(TactileFrame(self.next, np.full((11, 5), self.next), round(self.next * 50)))
            self.next += 0.02
        return out

    def reconnect(self, now: float) -> bool:
        self.reconnects += 1
        if self.back:
            self.unplugged = False
        return self.back

    def close(self) -> None: ...


class Keys:
    """Console stand-in: returns the queued events once, keeps the snapshots it was shown."""

    def __init__(self, *events: ConsoleEvent) -> None:
        self.events, self.snapshots = list(events), []

    def update(self, snapshot: LiveSnapshot) -> list[ConsoleEvent]:
        self.snapshots.append(snapshot)
        out, self.events = self.events, []
        return out


@dataclass
class Rig:
    setup: TrialSetup
    state: TrialState
    rec: TrialRecorder
    link: Telemetry
    clock: ManualClock
    path: Path

    def events(self, kind: str) -> list[dict]:
        return [e for e in read_events(self.path / "e.jsonl") if e["kind"] == kind]


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    clock = ManualClock()
    rec = TrialRecorder(EventLog(tmp_path / "e.jsonl", clock), BagRecorder(tmp_path / "bag"),
                        TsvAppender(tmp_path / "t.csv", TRAJECTORY_COLUMNS))
    room = Room.from_mapping(PROTOCOL)
    link = Telemetry(open_robot_link("sim", protocol=PROTOCOL, condition="joystick").gate.limits,
                     room=room, clock=clock, events=rec)
    setup = TrialSetup("P01", "tactile", Wanting(Velocity(0.1, 0.0)), link, clock, room=room, timeout_s=2.0)
    state = begin_trial(setup, rec)
    yield Rig(setup, state, rec, link, clock, tmp_path)
    rec.close()


def test_the_links_and_the_tactile_controller_meet_the_protocols_the_loop_declares() -> None:
    from interfaces.stretch.dds import DdsLink
    from interfaces.stretch.ros2 import Ros2Link
    from interfaces.tactile.controller import TactileController
    from interfaces.types import TactileInput

    sim = open_robot_link("sim", protocol=PROTOCOL, condition="joystick")
    assert isinstance(sim, RobotLink) and isinstance(sim, SimulatedLink)
    members = ("send", "latest_odometry", "close", "output", "estopped", "estop", "clear_estop",
               "publish_intent", "publish_tactile")
    for cls in (DdsLink, Ros2Link):  # made without middleware: their classes carry the members
        assert [m for m in members if not hasattr(cls, m)] == [] and not hasattr(cls, "step")
    assert all(hasattr(TactileController, m) for m in ("feed", "buffer"))
    assert not isinstance(Joystickish(), TactileInput) and isinstance(Wanting(), TactileInput)


def test_begin_logs_the_start_and_the_first_phase(rig: Rig) -> None:
    assert [e["name"] for e in rig.events("phase")] == ["start"]
    assert rig.events("trial_start")[0]["participant_id"] == "P01"
    assert rig.state.phase == "start" and rig.state.phase_times == {"start": 0.0} and rig.state.reason is None


def test_a_phase_is_marked_once_and_only_if_the_protocol_has_it(rig: Rig) -> None:
    rig.clock.advance(1.5)
    mark_phase(rig.setup, rig.state, rig.rec, "reached_table", "key")
    rig.clock.advance(1.0)
    mark_phase(rig.setup, rig.state, rig.rec, "reached_table", "room")  # already marked
    mark_phase(rig.setup, rig.state, rig.rec, "danced", "key")  # not a phase of the protocol
    assert rig.state.phase_times == {"start": 0.0, "reached_table": 1.5} and rig.state.phase == "reached_table"
    assert [(e["name"], e["source"]) for e in rig.events("phase")] == [("start", "trial"), ("reached_table", "key")]


def test_act_lets_the_participant_mark_phases(rig: Rig) -> None:
    seen = []

    class Actor:
        def act(self, now: float, pose: Pose2D | None, phase: str) -> list[str]:
            seen.append((now, pose, phase))
            return ["picked_bottle"]

    rig.setup.actor = Actor()
    act(rig.setup, rig.state, rig.rec, 0.0)
    assert seen == [(0.0, None, "start")]
    assert rig.events("phase")[-1] | {"name": "picked_bottle", "source": "participant"} == rig.events("phase")[-1]


def test_frames_reach_the_controller_the_bag_and_the_telemetry(rig: Rig) -> None:
    rig.setup.feed = Feed()
    controller = rig.setup.controller
    assert isinstance(controller, Wanting)
    take_frames(rig.setup, rig.state, rig.rec, controller, 0.1)
    rig.rec.boundary()
    assert [f.seq for f in controller.frames] == [0, 1, 2, 3, 4, 5] == [f.seq for f in rig.link.tactile]
    assert sum(m.topic == "/tacnav/tactile" for m in read_bag(rig.path / "bag")) == 6
    assert rig.state.taxels[0, 0] == pytest.approx(0.1)


def test_an_unplugged_sensor_stops_the_robot_and_is_retried_every_second(rig: Rig) -> None:
    feed = rig.setup.feed = Feed()
    controller = rig.setup.controller
    assert isinstance(controller, Wanting)
    feed.unplugged = True
    take_frames(rig.setup, rig.state, rig.rec, controller, 2.0)
    assert rig.state.sensor_down_since == 2.0 and rig.state.outcome.faults == 1
    assert drive(rig.setup, rig.state, rig.rec, 2.0) == Velocity.ZERO  # the controller still asks for 0.1 m/s
    take_frames(rig.setup, rig.state, rig.rec, controller, 2.5)
    assert feed.reconnects == 0  # not before a second has passed
    take_frames(rig.setup, rig.state, rig.rec, controller, 3.0)
    feed.back = True
    take_frames(rig.setup, rig.state, rig.rec, controller, 3.5)  # next try at 4.0
    take_frames(rig.setup, rig.state, rig.rec, controller, 4.0)
    assert feed.reconnects == 2 and rig.state.sensor_down_since is None
    faults = [(e["reason"], e["detail"]) for e in rig.events("fault")]
    assert faults == [("sensor_disconnected", "/dev/ttyACM0 unplugged"), ("sensor_reconnected", "after 2.0 s")]


def test_drive_returns_what_left_the_gate(rig: Rig) -> None:
    rig.setup.controller = Wanting(Velocity(5.0, 0.0))  # far above the condition's limit
    rig.clock.advance(0.05)
    sent = drive(rig.setup, rig.state, rig.rec, 0.05)
    assert sent == rig.link.gate.output and 0.0 < sent.linear < 5.0  # clamped and ramped by the gate


def test_a_lost_link_is_one_fault_and_its_return_another(rig: Rig) -> None:
    rig.link.close()  # a closed link refuses to send: RobotLinkError, as a lost one does
    for now in (0.05, 0.10, 0.15):
        assert drive(rig.setup, rig.state, rig.rec, now) == Velocity.ZERO
    assert rig.state.link_down and rig.state.outcome.faults == 1
    rig.link.reset()  # back
    drive(rig.setup, rig.state, rig.rec, 0.2)
    assert not rig.state.link_down and rig.state.outcome.faults == 1
    faults = [(e["reason"], e["detail"]) for e in rig.events("fault")]
    assert faults == [("link_lost", "SimLink is closed; open a new link (or reset() this one)"), ("link_restored", "")]


def test_the_decoder_state_is_shown_and_each_new_intent_published_once(rig: Rig) -> None:
    controller = rig.setup.controller
    assert isinstance(controller, Wanting)
    controller.last_raw, controller.buffer = Intent.TURN_LEFT, (Intent.TURN_LEFT, Intent.NEUTRAL)
    rig.rec("intent", intent="turn_left", raw="turn_left")
    show_decoder(rig.setup, rig.state, rig.rec, controller)
    show_decoder(rig.setup, rig.state, rig.rec, controller)
    assert rig.rec.raw is Intent.TURN_LEFT and rig.rec.buffer == (Intent.TURN_LEFT, Intent.NEUTRAL)
    controller.last_raw = None  # no new prediction: the last one stays on the console
    rig.rec("intent", intent="stop", raw="stop")
    show_decoder(rig.setup, rig.state, rig.rec, controller)
    assert rig.link.intents == [Intent.TURN_LEFT, Intent.STOP] and rig.rec.raw is Intent.STOP


def test_record_logs_a_command_when_it_changes_and_follows_the_odometry(rig: Rig) -> None:
    for k in range(1, 21):  # one second at 0.1 m/s through the gate's ramp
        now = k * 0.05
        record(rig.setup, rig.state, rig.rec, now, drive(rig.setup, rig.state, rig.rec, now))
        rig.link.step(0.05)
    record(rig.setup, rig.state, rig.rec, 1.05, drive(rig.setup, rig.state, rig.rec, 1.05))
    commands = [e["linear"] for e in rig.events("command")]
    assert commands == sorted(commands) and commands[-1] == pytest.approx(0.1) and len(set(commands)) == len(commands)
    assert rig.state.outcome.n_commands == len(commands)
    odom = rig.link.latest_odometry()
    assert odom is not None and rig.state.origin == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)  # the first: the start
    assert rig.state.outcome.path_m == pytest.approx(odom.x, abs=1e-3)  # straight ahead
    assert rig.setup.room is not None and rig.state.trail[-1] == rig.state.pose
    assert rig.state.pose == rig.setup.room.locate(odom.pose, rig.state.origin)
    rows = (rig.path / "t.csv").read_text().splitlines()
    assert len(rows) == 1 + 21 and rows[-1].endswith(",0.1,0,,start")  # cmd_linear, cmd_angular, intent, phase


def test_the_room_marks_the_table_then_the_return(rig: Rig) -> None:
    room = rig.setup.room
    assert room is not None
    rig.setup.auto_phases = True
    rig.state.pose = Pose2D(*room.table_stop, 0.0)
    room_phases(rig.setup, rig.state, rig.rec)
    assert "reached_table" in rig.state.phase_times and rig.state.reason is None
    rig.state.pose = room.start
    room_phases(rig.setup, rig.state, rig.rec)
    assert "returned" not in rig.state.phase_times  # not before the bottle
    mark_phase(rig.setup, rig.state, rig.rec, "picked_bottle", "participant")
    room_phases(rig.setup, rig.state, rig.rec)
    assert rig.state.reason == "returned" and rig.events("phase")[-1]["source"] == "room"


def test_without_auto_phases_the_room_marks_nothing(rig: Rig) -> None:
    assert rig.setup.room is not None
    rig.state.pose = Pose2D(*rig.setup.room.table_stop, 0.0)
    room_phases(rig.setup, rig.state, rig.rec)
    assert "reached_table" not in rig.state.phase_times


def test_console_keys_estop_mark_phases_and_abort(rig: Rig) -> None:
    keys = Keys(ConsoleEvent("estop", None, "space"), ConsoleEvent("phase", "reached_table", "t"))
    rig.setup.console = keys
    console(rig.setup, rig.state, rig.rec, 0.5, Velocity(0.05, 0.0))
    assert rig.link.estopped and rig.state.estop and rig.state.runstop_calls == []  # sim has no robot runstop
    assert rig.state.phase == "reached_table" and rig.events("phase")[-1]["source"] == "key"
    assert keys.snapshots[0].commanded == Velocity(0.05, 0.0) and keys.snapshots[0].elapsed_s == 0.5
    keys.events = [ConsoleEvent(ConsoleAction.PHASE, "returned", "r")]
    console(rig.setup, rig.state, rig.rec, 0.55, Velocity.ZERO)
    assert rig.state.reason == "returned" and keys.snapshots[-1].estop
    rig.state.reason = None
    keys.events = [ConsoleEvent("abort", None, "escape")]
    console(rig.setup, rig.state, rig.rec, 0.6, Velocity.ZERO)
    assert rig.state.reason == "aborted"


def test_the_console_shows_a_runstop_pressed_on_the_robot(rig: Rig) -> None:
    rig.setup.console = keys = Keys()
    rig.link.gate.estop("runstop")  # what a live link does on /is_runstopped
    console(rig.setup, rig.state, rig.rec, 0.1, Velocity.ZERO)
    assert keys.snapshots[0].estop and not rig.state.estop


def test_console_events_are_typed() -> None:
    assert ConsoleEvent("estop").kind is ConsoleAction.ESTOP
    with pytest.raises(ValueError, match=r"console event kind 'jump' is unknown; expected one of \['estop', 'phase'"):
        ConsoleEvent("jump")
    with pytest.raises(ValueError, match="a console phase event needs a phase name, got None"):
        ConsoleEvent("phase")


def test_the_timeout_ends_the_trial_and_the_flush_comes_every_five_seconds(rig: Rig) -> None:
    end_or_flush(rig.setup, rig.state, rig.rec, 1.95)
    assert rig.state.reason is None and rig.state.next_flush == 5.0
    end_or_flush(rig.setup, rig.state, rig.rec, 5.0)
    assert rig.state.reason == "timeout" and rig.state.next_flush == 10.0


def test_advance_steps_a_simulated_link_or_the_manual_clock(rig: Rig) -> None:
    advance(rig.setup, rig.state, 0.0)
    assert rig.clock.now() == pytest.approx(0.05) and rig.link.sim_time == pytest.approx(0.05, abs=0.02)

    class NotSimulated:  # a live-style link on a manual clock: the loop advances the clock itself
        def __init__(self, link: SimLink) -> None:
            self.link = link

        def __getattr__(self, name: str):  # noqa: ANN204
            if name == "step":
                raise AttributeError(name)
            return getattr(self.link, name)

    rig.setup.link = NotSimulated(rig.link)  # type: ignore[assignment]
    advance(rig.setup, rig.state, 0.05)
    assert rig.clock.now() == pytest.approx(0.10) and rig.link.sim_time == pytest.approx(0.05, abs=0.02)


def test_finish_completes_the_outcome_and_logs_the_end(rig: Rig) -> None:
    rig.clock.advance(1.25)
    rig.state.reason = "returned"
    rig.rec("collision", x=0.0, y=0.0, clearance=-0.01)
    outcome = finish_trial(rig.setup, rig.state, rig.rec)
    assert (outcome.reason, outcome.duration_s, outcome.collisions) == ("returned", 1.25, 1)
    assert rig.events("trial_end")[0] | {"reason": "returned", "duration_s": 1.25} == rig.events("trial_end")[0]


def test_a_frame_feed_needs_a_controller_that_takes_frames(tmp_path: Path) -> None:
    clock = ManualClock()
    rec = TrialRecorder(EventLog(tmp_path / "e.jsonl", clock), BagRecorder(tmp_path / "bag"),
                        TsvAppender(tmp_path / "t.csv", TRAJECTORY_COLUMNS))
    link = open_robot_link("sim", protocol=PROTOCOL, condition="joystick", clock=clock)
    setup = TrialSetup("P01", "joystick", Joystickish(), link, clock, feed=Feed())
    with pytest.raises(TypeError, match=r"controller <.*Joystickish.*> takes no tactile frames"):
        run_trial(setup, rec)
    rec.close()
    assert read_events(tmp_path / "e.jsonl") == []  # refused before anything was recorded
