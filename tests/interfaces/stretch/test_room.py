"""The room model: geometry against brute force, the pilot room's passage, waypoints."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from interfaces.compat import tomllib
from interfaces.stretch.room import Rect, Room
from interfaces.types import Pose2D

PILOT = Path(__file__).resolve().parents[3] / "protocols" / "pilot.toml"


@pytest.fixture(scope="module")
def room() -> Room:
    with PILOT.open("rb") as f:
        return Room.from_mapping(tomllib.load(f))


def brute_force_gap(room: Room, pose: Pose2D, rect: Rect, n: int = 400) -> float:
    """Distance from densely sampled footprint outline points to ``rect`` (0 inside)."""
    corners = room.footprint_corners(pose)
    pts = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        s = np.linspace(0.0, 1.0, n)[:, None]
        pts.append(a + s * (b - a))
    p = np.concatenate(pts)
    dx = np.maximum.reduce([rect.x_min - p[:, 0], np.zeros(len(p)), p[:, 0] - rect.x_max])
    dy = np.maximum.reduce([rect.y_min - p[:, 1], np.zeros(len(p)), p[:, 1] - rect.y_max])
    return float(np.hypot(dx, dy).min())


def test_pilot_room_from_the_protocol(room: Room) -> None:
    assert room.size == (7.0, 4.0)
    assert room.start == Pose2D(6.2, 1.0, pytest.approx(math.pi))
    assert len(room.obstacles) == 3
    assert room.footprint == (0.34, 0.33)


def test_footprint_corners_follow_the_heading(room: Room) -> None:
    corners = room.footprint_corners(Pose2D(1.0, 2.0, math.pi / 2))
    # Turned left by 90 deg: the length (0.34) now runs along y.
    assert corners[:, 0].min() == pytest.approx(1.0 - 0.165)
    assert corners[:, 1].max() == pytest.approx(2.0 + 0.17)


def test_clearance_to_walls_by_hand(room: Room) -> None:
    # Centre of an empty stretch of floor near the bottom wall, heading +x.
    assert room.clearance(Pose2D(5.0, 0.5, 0.0)) == pytest.approx(0.5 - 0.165)
    # Pushed 5 cm into the bottom wall.
    assert room.clearance(Pose2D(5.0, 0.115, 0.0)) == pytest.approx(-0.05)


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(2.4, 4.6),
    y=st.floats(1.0, 3.0),
    yaw=st.floats(-math.pi, math.pi),
)
def test_clearance_matches_brute_force_near_the_passage(room: Room, x: float, y: float, yaw: float) -> None:
    pose = Pose2D(x, y, yaw)
    walls = [room.obstacles[0], room.obstacles[1]]
    exact = min(brute_force_gap(room, pose, r) for r in walls)
    c = room.clearance(pose)
    if exact > 1e-6:
        # Disjoint: the same distance (walls of the room are farther away here).
        assert c == pytest.approx(exact, abs=2e-3)
    else:
        assert c <= 1e-9


def test_driving_through_the_middle_of_the_passage_is_clear(room: Room) -> None:
    # The passage: x 3.3..3.7, y 1.8..2.7. Centred and heading -x: 0.45 - 0.165 m each side.
    for x in np.linspace(4.2, 2.8, 50):
        c = room.clearance(Pose2D(x, 2.25, math.pi))
        assert c >= 0.285 - 1e-9
    assert room.clearance(Pose2D(3.5, 2.25, math.pi)) == pytest.approx(0.285)


def test_hugging_the_lower_wall_is_a_near_miss(room: Room) -> None:
    c = room.clearance(Pose2D(3.5, 2.0, math.pi))
    assert c == pytest.approx(2.0 - 0.165 - 1.8)
    assert 0 < c < room.near_miss_m


def test_the_start_line_runs_into_the_lower_wall(room: Room) -> None:
    # Straight from the start (y = 1.0) the robot's front meets the wall at x = 3.7 + 0.17.
    assert room.clearance(Pose2D(3.88, 1.0, math.pi)) == pytest.approx(0.01)
    assert room.collides(Pose2D(3.86, 1.0, math.pi))


def test_turned_in_the_passage_corners_collide(room: Room) -> None:
    # Across the passage (heading +y) it still fits: 0.9 m gap vs 0.34 m length...
    assert not room.collides(Pose2D(3.5, 2.25, math.pi / 2))
    # ...but not 0.3 m off centre, where the corner reaches into the upper wall.
    assert room.collides(Pose2D(3.5, 2.6, math.pi / 4))


def test_waypoints(room: Room) -> None:
    assert room.waypoint(room.start) == "start"
    assert room.in_start(Pose2D(6.0, 1.2, 0.0))
    assert room.waypoint(Pose2D(1.4, 1.2, math.pi)) == "table"
    assert room.at_table(Pose2D(1.6, 1.3, 0.0))
    assert room.waypoint(Pose2D(3.5, 2.25, 0.0)) == ""


def test_locate_turns_odometry_into_room_poses(room: Room) -> None:
    # Odometry starts at zero at the start pose (facing -x): 1 m forward is 1 m towards the table.
    p = room.locate(Pose2D(1.0, 0.0, 0.0))
    assert (p.x, p.y) == (pytest.approx(5.2), pytest.approx(1.0))
    # With an odometry origin recorded at the start pose.
    origin = Pose2D(2.0, 3.0, math.pi / 2)
    p = room.locate(Pose2D(2.0, 4.0, math.pi / 2), origin)
    assert (p.x, p.y, p.yaw) == (pytest.approx(5.2), pytest.approx(1.0), pytest.approx(math.pi))


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"size": [7.0]}, r"\[room\] size = \[7.0\]: expected a list of 2"),
        ({"start": "here"}, r"\[room\] start = 'here'"),
        ({"obstacles": [[1.0, 1.0, 0.5, 2.0]]}, r"obstacles\[0\] = \[1.0, 1.0, 0.5, 2.0\]"),
        ({"near_miss_m": -1}, r"\[room\] near_miss_m = -1"),
    ],
)
def test_bad_room_tables_are_named(change: dict, match: str) -> None:
    with PILOT.open("rb") as f:
        protocol = tomllib.load(f)
    protocol["room"].update(change)
    with pytest.raises(ValueError, match=match):
        Room.from_mapping(protocol)


def test_missing_tables_are_named() -> None:
    with pytest.raises(ValueError, match=r"needs a \[robot\] table"):
        Room.from_mapping({"room": {}})
