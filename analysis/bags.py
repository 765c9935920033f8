"""Read the streams of a condition's ROS 2 bag with rosbags (MCAP or sqlite3 storage)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from analysis.loading import StudyDataError

__all__ = ["TOPIC_CMD", "TOPIC_INTENT", "TOPIC_ODOM", "BagStreams", "read_bag"]

TOPIC_CMD = "/stretch/cmd_vel"
TOPIC_ODOM = "/odom"
TOPIC_INTENT = "/tacnav/intent"


@dataclass(frozen=True)
class BagStreams:
    """The streams of one condition's ROS 2 bag that the analysis uses.

    Attributes
    ----------
    odom : DataFrame
        Columns ``t`` (s), ``x``, ``y`` (m), ``yaw`` (rad), ``linear`` (m/s),
        ``angular`` (rad/s); one row per ``/odom`` message, time-sorted.
    cmd : DataFrame
        Columns ``t`` (s), ``linear`` (m/s), ``angular`` (rad/s); one row per
        ``/stretch/cmd_vel`` message.
    intents : DataFrame
        Columns ``t`` (s), ``intent`` (str); one row per ``/tacnav/intent``.
    """

    odom: pd.DataFrame
    cmd: pd.DataFrame
    intents: pd.DataFrame


def read_bag(path: Path, clock_offset_ns: int = 0) -> BagStreams:
    """Read the ``/odom``, ``/stretch/cmd_vel`` and ``/tacnav/intent`` streams of a bag.

    Parameters
    ----------
    path : Path
        The bag folder.
    clock_offset_ns : int
        The trial's ``clock_offset_ns`` (its ``trial_start`` event): log times
        (ROS time, ns since the epoch) minus it are the trial clock, the time
        base of the event log. 0 for a bag from before (its log times were the
        trial clock).

    Time stamps ``t`` are the bag's log times on the trial clock, in s.

    Raises
    ------
    StudyDataError
        The folder is not a readable ROS 2 bag, or has no ``/odom``.
    """
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_HUMBLE)
    odom: list[tuple[float, ...]] = []
    cmd: list[tuple[float, float, float]] = []
    intents: list[tuple[float, str]] = []
    try:
        with Reader(path) as reader:
            wanted = [c for c in reader.connections if c.topic in (TOPIC_CMD, TOPIC_ODOM, TOPIC_INTENT)]
            for conn, stamp, raw in reader.messages(connections=wanted):
                t = (stamp - clock_offset_ns) * 1e-9  # integers: exact before the float
                msg: Any = typestore.deserialize_cdr(raw, conn.msgtype)  # the message type depends on the topic
                if conn.topic == TOPIC_ODOM:
                    q = msg.pose.pose.orientation
                    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
                    p = msg.pose.pose.position
                    tw = msg.twist.twist
                    odom.append((t, p.x, p.y, yaw, tw.linear.x, tw.angular.z))
                elif conn.topic == TOPIC_CMD:
                    cmd.append((t, msg.linear.x, msg.angular.z))
                else:
                    intents.append((t, str(msg.data)))
    except Exception as exc:  # rosbags raises several unrelated types for bad bags
        if isinstance(exc, StudyDataError):
            raise
        raise StudyDataError(f"{path}: not a readable ROS 2 bag: {exc}") from exc
    if not odom:
        raise StudyDataError(f"{path}: bag has no {TOPIC_ODOM} messages")
    return BagStreams(
        odom=pd.DataFrame(odom, columns=["t", "x", "y", "yaw", "linear", "angular"]).sort_values(
            "t", ignore_index=True),
        cmd=pd.DataFrame(cmd, columns=["t", "linear", "angular"]).sort_values("t", ignore_index=True),
        intents=pd.DataFrame(intents, columns=["t", "intent"]),
    )
