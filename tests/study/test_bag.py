from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

from interfaces.types import OdometrySample, Velocity
from study.bag import TOPICS, BagRecorder, is_complete, read_bag, recover_bag
from study.errors import StorageError
from study.timebase import TimeBase

_WRITER = """
import sys, numpy as np
from study.bag import BagRecorder
from study.timebase import TimeBase
from interfaces.types import Velocity, OdometrySample
r = BagRecorder(sys.argv[1], time_base=TimeBase(1_700_000_000_000_000_000))
for i in range(100):
    t = i * 0.05
    r.write_command(t, Velocity(0.1, 0.01 * i))
    r.write_odometry(t, OdometrySample(t, 0.005 * i, 0.0, 0.0, 0.1, 0.0))
    r.write_tactile(t, np.full((11, 5), i, dtype=float))
r.boundary()
for i in range(100, 150):
    r.write_intent(i * 0.05, "after-boundary")
print("boundary", flush=True)
sys.stdin.read()
"""


def test_roundtrip_with_mcap_library(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    with BagRecorder(bag, time_base=TimeBase(1_700_000_000_000_000_000)) as r:
        r.write_command(0.0, Velocity(0.1, -0.2))
        r.write_odometry(0.05, OdometrySample(0.05, 1.0, 2.0, 0.5, 0.1, -0.2))
        r.write_intent(0.1, "turn_left")
        r.write_tactile(0.1, np.arange(55.0).reshape(11, 5))
    assert is_complete(bag) and (bag / "metadata.yaml").exists()
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with next(bag.glob("*.mcap")).open("rb") as f:
        got = {c.topic: ts.deserialize_cdr(m.data, s.name) for s, c, m in make_reader(f).iter_messages()}
    assert got["/stretch/cmd_vel"].angular.z == -0.2
    odom = got["/odom"]
    assert (odom.pose.pose.position.x, odom.pose.pose.orientation.z) == (1.0, pytest.approx(np.sin(0.25)))
    assert got["/tacnav/intent"].data == "turn_left"
    tac = got["/tacnav/tactile"]
    assert tac.data.reshape(11, 5)[2, 3] == 13.0 and [d.size for d in tac.layout.dim] == [11, 5]


def test_never_overwrites(tmp_path: Path) -> None:
    (tmp_path / "b").mkdir()
    with pytest.raises(StorageError, match="already exists"):
        BagRecorder(tmp_path / "b")


def test_kill9_keeps_everything_before_the_boundary(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    proc = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(bag)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "boundary"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    assert not is_complete(bag)
    torn = read_bag(bag)
    assert sum(m.topic == "/odom" for m in torn) == 100
    out = recover_bag(bag)
    assert out == tmp_path / "b-recovered" and is_complete(out)
    with next(out.glob("*.mcap")).open("rb") as f:
        reader = make_reader(f)
        counts = reader.get_summary().statistics.channel_message_counts
        topics = {c.id: c.topic for c in reader.get_summary().channels.values()}
    by_topic = {topics[k]: v for k, v in counts.items()}
    assert by_topic["/stretch/cmd_vel"] == by_topic["/odom"] == by_topic["/tacnav/tactile"] == 100


def test_metadata_is_version_8_with_every_field_humble_reads(tmp_path: Path) -> None:
    """ROS 2 Humble's rosbag2 (0.15, rosbag2_storage metadata_io.cpp) decodes these fields and types;
    version 9 writes offered_qos_profiles as a list, which Humble's ``as<std::string>()`` refuses."""
    from ruamel.yaml import YAML

    bag = tmp_path / "b"
    offset = 1_765_000_000_000_000_000
    with BagRecorder(bag, time_base=TimeBase(offset)) as r:
        r.write_command(1.0, Velocity(0.1, 0.0))
        r.write_intent(2.5, "stop")
    info = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 8 and info["storage_identifier"] == "mcap"
    assert info["duration"]["nanoseconds"] == 1_500_000_000
    assert info["starting_time"]["nanoseconds_since_epoch"] == offset + 1_000_000_000
    assert info["message_count"] == 2
    assert info["relative_file_paths"] == [next(bag.glob("*.mcap")).name]
    assert isinstance(info["compression_format"], str) and isinstance(info["compression_mode"], str)
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == set(TOPICS)  # every topic, the latched ones with their QoS as a string too
    for entry in topics.values():
        meta = entry["topic_metadata"]
        assert isinstance(meta["type"], str) and meta["serialization_format"] == "cdr"
        assert isinstance(meta["offered_qos_profiles"], str)  # a string, as Humble reads it
        assert isinstance(entry["message_count"], int)
    [file] = info["files"]
    assert (file["path"], file["message_count"]) == (info["relative_file_paths"][0], 2)
    assert file["starting_time"]["nanoseconds_since_epoch"] == offset + 1_000_000_000
    assert file["duration"]["nanoseconds"] == 1_500_000_000
    assert info["custom_data"] == {"tacnav.clock": "monotonic", "tacnav.clock_offset_ns": str(offset)}


def test_log_times_are_ros_time_and_robot_stamps_are_kept(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    tb = TimeBase(1_765_000_000_000_000_000 - 86_400_000_000_000)  # a day of uptime
    robot_stamp = 1_765_000_000_020_000_001  # the driver's own clock, not the study computer's
    with BagRecorder(bag, time_base=tb) as r:
        r.write_odometry(86_400.05, OdometrySample(86_400.04, 1.0, 0.0, 0.0, 0.1, 0.0, robot_stamp))
        r.write_odometry(86_400.10, OdometrySample(86_400.09, 1.1, 0.0, 0.0, 0.1, 0.0))  # simulated: no stamp
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with next(bag.glob("*.mcap")).open("rb") as f:
        got = [
            (m.log_time, m.publish_time, ts.deserialize_cdr(m.data, s.name))
            for s, c, m in make_reader(f).iter_messages()
        ]
    (log1, pub1, first), (log2, _, second) = got
    assert log1 == pub1 == 1_765_000_000_050_000_000 and log2 == 1_765_000_000_100_000_000
    assert first.header.stamp.sec * 10**9 + first.header.stamp.nanosec == robot_stamp
    assert second.header.stamp.sec * 10**9 + second.header.stamp.nanosec == tb.ros_ns(86_400.09)


def test_a_bag_needs_its_time_base(tmp_path: Path) -> None:
    with BagRecorder(tmp_path / "b") as r:
        with pytest.raises(StorageError, match=r"has no time base: set_time_base\(\) before writing"):
            r.write_command(0.0, Velocity.ZERO)
        r.set_time_base(TimeBase(10))
        with pytest.raises(StorageError, match="already has its time base: one offset per trial"):
            r.set_time_base(TimeBase(20))
