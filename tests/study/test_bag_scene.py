"""Bags for Foxglove and ros2 bag: TF tree, room markers, tactile image, joystick, robot state.

Read back with the ``mcap`` library and rosbags' typestore (ROS 2 Humble definitions).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

from interfaces.compat import tomllib
from interfaces.stretch.kinematics import compose
from interfaces.stretch.room import Room
from interfaces.types import OdometrySample, Pose2D, Velocity
from study.bag import LATCHED, TOPICS, BagRecorder
from study.timebase import TimeBase

ROOT = Path(__file__).resolve().parents[2]
TS = get_typestore(Stores.ROS2_HUMBLE)


@pytest.fixture(scope="module")
def room() -> Room:
    with (ROOT / "protocols" / "pilot.toml").open("rb") as f:
        return Room.from_mapping(tomllib.load(f))


def _messages(bag: Path) -> list[tuple[str, str, int, Any]]:
    (mcap_file,) = bag.glob("*.mcap")
    with mcap_file.open("rb") as f:
        return [(c.topic, s.name, m.log_time, TS.deserialize_cdr(m.data, s.name))
                for s, c, m in make_reader(f).iter_messages()]


def _pose(transform: Any) -> Pose2D:
    q = transform.rotation
    return Pose2D(transform.translation.x, transform.translation.y, 2 * math.atan2(q.z, q.w))


@pytest.fixture(scope="module")
def scene_bag(room: Room, tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("scene") / "b"
    first = OdometrySample(0.05, 0.3, -0.2, 0.4, 0.0, 0.0)  # the odometry frame does not start at the room's start
    with BagRecorder(bag, room=room, time_base=TimeBase(offset_ns=1_765_000_000 * 10**9, clock="test")) as r:
        r.write_command(0.0, Velocity(0.1, 0.0))
        for i in range(5):
            t = 0.05 * (i + 1)
            r.write_odometry(t, first._replace(t=t, x=first.x + 0.01 * i))
        r.write_tactile(0.1, np.arange(55.0).reshape(11, 5))
        r.write_joy(0.15, [0.25, -1.0])
        r.write_robot_state(0.2, mode="navigation")
        r.write_robot_state(0.25, runstopped=True)
    return bag


def test_tf_tree_puts_the_first_odometry_at_the_room_start(scene_bag: Path, room: Room) -> None:
    msgs = _messages(scene_bag)
    (static,) = [m for topic, _, _, m in msgs if topic == "/tf_static"]
    (anchor,) = static.transforms
    assert (anchor.header.frame_id, anchor.child_frame_id) == ("map", "odom")
    dynamic = [m.transforms[0] for topic, _, _, m in msgs if topic == "/tf"]
    assert len(dynamic) == 5 and {(t.header.frame_id, t.child_frame_id) for t in dynamic} == {("odom", "base_link")}
    at_start = compose(_pose(anchor.transform), _pose(dynamic[0].transform))
    assert (at_start.x, at_start.y) == pytest.approx((room.start.x, room.start.y))
    assert math.remainder(at_start.yaw - room.start.yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_room_markers_are_latched_in_the_map_frame(scene_bag: Path, room: Room) -> None:
    (markers,) = [m for topic, _, _, m in _messages(scene_bag) if topic == "/tacnav/room"]
    by_ns: dict[str, list[Any]] = {}
    for marker in markers.markers:
        assert marker.header.frame_id == "map"
        by_ns.setdefault(marker.ns, []).append(marker)
    assert set(by_ns) == {"walls", "obstacles", "start", "table_stop"}
    cubes = sorted((m.pose.position.x, m.pose.position.y, m.scale.x, m.scale.y) for m in by_ns["obstacles"])
    want = sorted(((r.x_min + r.x_max) / 2, (r.y_min + r.y_max) / 2, r.x_max - r.x_min, r.y_max - r.y_min)
                  for r in room.obstacles)
    assert np.allclose(cubes, want)
    (walls,) = by_ns["walls"]
    assert [(p.x, p.y) for p in walls.points] == [(0, 0), (7, 0), (7, 4), (0, 4), (0, 0)]
    (mcap_file,) = scene_bag.glob("*.mcap")
    with mcap_file.open("rb") as f:
        channels = {c.topic: c.metadata for c in make_reader(f).get_summary().channels.values()}
    for topic in LATCHED:  # transient local (durability 1): latched for late subscribers, as ros2 bag replays it
        assert "durability: 1" in channels[topic]["offered_qos_profiles"], channels[topic]
    assert channels["/tf"]["offered_qos_profiles"] == ""


def test_tactile_image_and_joystick(scene_bag: Path) -> None:
    msgs = _messages(scene_bag)
    (image,) = [(t, m) for topic, _, t, m in msgs if topic == "/tacnav/tactile/image"]
    log_time, img = image
    assert (img.height, img.width, img.encoding, img.step, img.is_bigendian) == (11, 5, "32FC1", 20, 0)
    frame = np.frombuffer(img.data.tobytes(), dtype="<f4").reshape(11, 5)
    assert frame[2, 3] == 13.0 and img.header.frame_id == "tactile_skin"
    assert img.header.stamp.sec * 10**9 + img.header.stamp.nanosec == log_time
    (joy,) = [m for topic, _, _, m in msgs if topic == "/joy"]
    assert joy.axes.tolist() == [0.25, -1.0]
    (mode,) = [m for topic, _, _, m in msgs if topic == "/mode"]
    (runstop,) = [m for topic, _, _, m in msgs if topic == "/is_runstopped"]
    assert mode.data == "navigation" and runstop.data is True
    assert {topic: name for topic, name, _, _ in msgs} == {t: TOPICS[t] for t in {topic for topic, *_ in msgs}}
