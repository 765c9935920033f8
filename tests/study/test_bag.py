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
from study.bag import BagRecorder, is_complete, read_bag, recover_bag
from study.errors import StorageError

_WRITER = """
import sys, numpy as np
from study.bag import BagRecorder
from interfaces.types import Velocity, OdometrySample
r = BagRecorder(sys.argv[1])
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
    with BagRecorder(bag) as r:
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
