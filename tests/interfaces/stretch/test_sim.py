"""The sim link driven as the trial loop drives it: kinematics, gate, room (its speed: `tacnav bench`)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from interfaces.clock import ManualClock
from interfaces.compat import tomllib
from interfaces.errors import RobotLinkError
from interfaces.events import EventRecorder
from interfaces.stretch import open_robot_link
from interfaces.stretch.kinematics import BaseParams
from interfaces.stretch.room import Room
from interfaces.stretch.safety import SafetyLimits
from interfaces.stretch.sim import SimLink
from interfaces.types import Pose2D, RobotLink, Velocity

PILOT = Path(__file__).resolve().parents[3] / "protocols" / "pilot.toml"
DT = 0.05  # the trial loop's 20 Hz


@pytest.fixture(scope="module")
def protocol() -> dict:
    with PILOT.open("rb") as f:
        return tomllib.load(f)


@pytest.fixture(scope="module")
def room(protocol: dict) -> Room:
    return Room.from_mapping(protocol)


def run(link: SimLink, v: Velocity, seconds: float) -> None:
    for _ in range(round(seconds / DT)):
        link.send(v)
        link.step(DT)


def test_is_a_robot_link_and_comes_from_the_registry(protocol: dict) -> None:
    link = open_robot_link("sim", protocol=protocol, condition="joystick")
    assert isinstance(link, RobotLink)
    assert link.gate.limits.max_linear == 0.10
    with pytest.raises(ValueError, match="robot link 'gazebo' is unknown"):
        open_robot_link("gazebo")


def test_odometry_at_30_hz_in_the_odometry_frame(room: Room) -> None:
    link = SimLink(SafetyLimits(0.1, 0.5), room=room)
    assert link.latest_odometry() is None
    run(link, Velocity(0.1, 0.0), 1.0)
    odom = link.latest_odometry()
    assert odom is not None
    assert odom.t == pytest.approx(1.0)
    assert round(odom.t * 30) == pytest.approx(odom.t * 30)
    # Forward along the odometry frame's x; in the room, towards -x from the start.
    assert odom.x > 0 and odom.y == pytest.approx(0.0, abs=1e-12)
    assert room.locate(odom.pose).x == pytest.approx(link.room_pose.x)


def test_straight_run_through_gate_ramp_and_base_by_hand() -> None:
    # Gate ramps at 0.5 m/s^2 (its output steps every 0.05 s); the base follows at 1 m/s^2.
    limits = SafetyLimits(max_linear=0.1, max_angular=0.5, max_linear_accel=0.5)
    link = SimLink(limits, params=BaseParams(max_linear_accel=1e9))
    run(link, Velocity(0.1, 0.0), 3.0)
    # Gate output: 0 at t=0, then +0.025 per 0.05 s until 0.1 at t=0.2 s (piecewise constant).
    expected = sum(min(0.025 * k, 0.1) * DT for k in range(60))
    assert link.latest_odometry().x == pytest.approx(expected, abs=1e-9)


def test_arc_through_the_link_matches_the_circle() -> None:
    limits = SafetyLimits(max_linear=0.2, max_angular=0.5, max_linear_accel=1e9)
    params = BaseParams(max_linear_accel=1e9, max_angular_accel=1e9)
    link = SimLink(limits, params=params)
    link.send(Velocity(0.2, 0.5))
    link.step(DT)  # the first output (no time passed yet) turns in place: no linear ramp from rest
    t0, p0 = link.sim_time, link.room_pose  # from here on (0.2, 0.5) exactly
    run(link, Velocity(0.2, 0.5), 4.0)
    t, p = link.sim_time - t0, link.room_pose
    r = 0.2 / 0.5
    # In p0's frame the arc ends at (r sin(wt), r (1 - cos(wt))), turned by wt.
    dx, dy = p.x - p0.x, p.y - p0.y
    c, s = math.cos(p0.yaw), math.sin(p0.yaw)
    assert t == pytest.approx(4.0)
    assert c * dx + s * dy == pytest.approx(r * math.sin(0.5 * t), abs=1e-9)
    assert -s * dx + c * dy == pytest.approx(r * (1 - math.cos(0.5 * t)), abs=1e-9)
    assert p.yaw - p0.yaw == pytest.approx(0.5 * t, abs=1e-9)


def test_watchdog_stops_the_simulated_robot_when_the_loop_stops_sending() -> None:
    events = EventRecorder()
    link = SimLink(SafetyLimits(0.1, 0.5), events=events)
    run(link, Velocity(0.1, 0.0), 2.0)
    link.step(1.0)  # the loop stalls: no send for 1 s
    assert link.latest_odometry().linear == 0.0
    assert link.gate.output == Velocity.ZERO
    assert [e["reason"] for e in events.of_kind("safety")] == ["watchdog"]


def test_straight_from_the_start_hits_the_passage_wall(room: Room) -> None:
    events = EventRecorder()
    link = SimLink(SafetyLimits(0.15, 0.5), room=room, events=events)
    run(link, Velocity(0.15, 0.0), 25.0)
    collisions = events.of_kind("collision")
    assert len(collisions) == 1
    # The front (0.17 m ahead of the centre) meets the lower wall's face at x = 3.7.
    assert collisions[0]["x"] == pytest.approx(3.87, abs=0.01)
    assert collisions[0]["clearance"] <= 0
    # Stopped where it touched, never inside the wall.
    assert room.clearance(link.room_pose) > 0
    assert link.room_pose.x == pytest.approx(3.87, abs=0.01)


def test_centred_through_the_passage_is_clean(room: Room) -> None:
    events = EventRecorder()
    link = SimLink(SafetyLimits(0.15, 0.5), room=room, events=events, start=Pose2D(4.6, 2.25, math.pi))
    run(link, Velocity(0.15, 0.0), 12.0)
    assert link.room_pose.x < 3.0  # through
    assert events.of_kind("collision") == [] and events.of_kind("near_miss") == []


def test_hugging_the_passage_wall_is_one_near_miss(room: Room) -> None:
    events = EventRecorder()
    link = SimLink(SafetyLimits(0.15, 0.5), room=room, events=events, start=Pose2D(4.6, 1.99, math.pi))
    run(link, Velocity(0.15, 0.0), 12.0)
    assert link.room_pose.x < 3.0
    (near,) = events.of_kind("near_miss")
    assert 0 < near["clearance"] < room.near_miss_m
    assert events.of_kind("collision") == []


def test_turning_into_the_passage_wall_collides(room: Room) -> None:
    events = EventRecorder()
    link = SimLink(SafetyLimits(0.15, 0.5), room=room, events=events, start=Pose2D(3.5, 2.25, math.pi))
    run(link, Velocity(0.15, -0.5), 6.0)  # a tight right turn inside the passage
    assert len(events.of_kind("collision")) == 1
    assert room.clearance(link.room_pose) > 0


def test_deterministic_under_a_seed(protocol: dict) -> None:
    params = BaseParams(velocity_noise=0.05)

    def trial(seed: int) -> Pose2D:
        link = open_robot_link("sim", protocol=protocol, condition="voice", params=params, seed=seed)
        run(link, Velocity(0.14, 0.2), 10.0)
        return link.room_pose

    assert trial(3) == trial(3)
    assert trial(3) != trial(4)


def test_estop_close_and_exception_exit_publish_zero(room: Room) -> None:
    link = SimLink(SafetyLimits(0.15, 0.5), room=room)
    run(link, Velocity(0.1, 0.0), 1.0)
    link.estop("test")
    run(link, Velocity(0.1, 0.0), 1.0)
    assert link.latest_odometry().linear == 0.0
    link.clear_estop()
    run(link, Velocity(0.1, 0.0), 1.0)
    assert link.latest_odometry().linear > 0.0

    with pytest.raises(RuntimeError, match="caller failed"):
        with SimLink(SafetyLimits(0.15, 0.5)) as other:
            run(other, Velocity(0.1, 0.0), 1.0)
            raise RuntimeError("caller failed")
    assert other.gate.closed and other.gate.output == Velocity.ZERO
    other.step(1.0)
    assert other.latest_odometry().linear == 0.0
    with pytest.raises(RobotLinkError, match="SimLink is closed"):
        other.send(Velocity(0.1, 0.0))


def test_step_needs_a_manual_clock() -> None:
    class Wall:
        def now(self) -> float:
            return time.monotonic()

    link = SimLink(SafetyLimits(0.1, 0.5), clock=Wall())
    with pytest.raises(TypeError, match="step\\(\\) needs a ManualClock"):
        link.step(0.05)
    link.update()  # follows the wall clock instead


def test_a_shared_clock_advanced_by_the_loop(room: Room) -> None:
    clock = ManualClock(100.0)
    link = SimLink(SafetyLimits(0.1, 0.5), room=room, clock=clock)
    for _ in range(20):
        link.send(Velocity(0.1, 0.0))
        clock.advance(DT)
    odom = link.latest_odometry()
    assert odom.t == pytest.approx(101.0)


def _into_the_passage_wall(room: Room, events: EventRecorder) -> SimLink:
    """A base driven obliquely (facing -x, 0.4 rad towards -y) into the lower passage wall's face, touching it."""
    link = SimLink(SafetyLimits(0.15, 0.5), room=room, events=events, start=Pose2D(4.3, 1.0, math.pi + 0.4))
    run(link, Velocity(0.15, 0.0), 8.0)
    assert len(events.of_kind("collision")) == 1
    return link


def test_a_base_touching_a_wall_turns_in_place_away_from_it(room: Room) -> None:
    events = EventRecorder()
    link = _into_the_passage_wall(room, events)
    touched = room.clearance(link.room_pose)
    yaw = link.room_pose.yaw
    run(link, Velocity(0.0, -0.5), 0.9)  # turn right: the front-right corner swings off the wall (squaring up)
    assert abs(link.room_pose.yaw - yaw) > 0.3
    assert room.clearance(link.room_pose) > touched + 0.03
    run(link, Velocity(0.0, -0.5), 2.0)  # on past square until the front-left corner touches: never into it
    assert 0 < room.clearance(link.room_pose) < 0.01
    assert len(events.of_kind("collision")) == 1


def test_a_turn_away_with_a_stray_forward_speed_still_turns_and_never_enters_the_wall(room: Room) -> None:
    """The study's stuck run: a turn away from a wall with a forward speed left over from a false speed_up."""
    events = EventRecorder()
    link = _into_the_passage_wall(room, events)
    yaw = link.room_pose.yaw
    for _ in range(round(2.0 / DT)):
        link.send(Velocity(0.05, -0.5))
        link.step(DT)
        assert room.clearance(link.room_pose) > 0
    assert abs(link.room_pose.yaw - yaw) > 0.3


def test_head_on_against_a_wall_it_stays_put_and_clear(room: Room) -> None:
    """Square onto a wall any rotation of the footprint overlaps it (and the gate never sends reverse)."""
    events = EventRecorder()
    link = SimLink(SafetyLimits(0.15, 0.5), room=room, events=events)
    run(link, Velocity(0.15, 0.0), 25.0)
    stuck = link.room_pose
    for v in (Velocity(0.15, 0.5), Velocity(0.0, -0.5)):
        run(link, v, 1.0)
        assert link.room_pose.x == pytest.approx(stuck.x, abs=1e-9) and room.clearance(link.room_pose) > 0


@settings(max_examples=40, deadline=None)
@given(
    st.floats(0.0, 2 * math.pi),
    st.lists(st.tuples(st.floats(0.0, 0.15), st.floats(-0.5, 0.5)), min_size=1, max_size=12),
)
def test_whatever_it_is_told_the_base_never_overlaps_a_wall(room: Room, yaw: float, commands: list) -> None:
    """Random speeds for 1.5 s each from a pose near the passage: every simulated pose stays clear."""
    link = SimLink(SafetyLimits(0.15, 0.5), room=room, start=Pose2D(4.1, 1.9, yaw))
    for linear, angular in commands:
        for _ in range(round(1.5 / DT)):
            link.send(Velocity(linear, angular))
            link.step(DT)
            assert room.clearance(link.room_pose) > 0
