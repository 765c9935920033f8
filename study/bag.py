"""ROS 2 bags (rosbags, MCAP storage) of a condition, written crash-safely.

Topics (``docs/data-format.md``): ``/stretch/cmd_vel`` (geometry_msgs/msg/Twist),
``/odom`` (nav_msgs/msg/Odometry), ``/tacnav/intent`` (std_msgs/msg/String)
and ``/tacnav/tactile`` (std_msgs/msg/Float32MultiArray, 11 x 5, row-major,
rows around the circumference); for Foxglove and ``ros2 bag`` also ``/tf``
and ``/tf_static`` (``map -> odom -> base_link``), ``/tacnav/room`` (the room
as a latched visualization_msgs/msg/MarkerArray), ``/tacnav/tactile/image``
(sensor_msgs/msg/Image, 11 x 5 ``32FC1``), ``/joy`` (sensor_msgs/msg/Joy) and
the driver's ``/mode`` and ``/is_runstopped`` where the link sees them
(``study.bag_scene``). A new topic is one entry in :data:`TOPICS` and one
``write_*`` method calling :meth:`BagRecorder.write_message`.

Time: log times are ROS time (ns since the Unix epoch) through the trial's
:class:`~study.timebase.TimeBase` (one offset from the trial clock, kept in
the bag's custom data as ``tacnav.clock_offset_ns``); an odometry message
keeps the robot's own header stamp when it has one (a live link), else it is
stamped with its time through the same time base. The metadata is rosbag2
version 8, which ROS 2 Humble (the Stretch 3's distribution) and Jazzy read:
version 9 writes ``offered_qos_profiles`` as a YAML list where Humble
expects a string.

Crash safety: rosbags' MCAP writer keeps a chunk in memory until it reaches
1 MiB and writes the summary and ``metadata.yaml`` only on close. At every task
boundary :meth:`BagRecorder.boundary` closes the pending chunk, flushes and
fsyncs, so after a kill -9 every message written before the last boundary is
in a complete chunk on disk. :func:`recover_bag` reads those chunks back with
the ``mcap`` library and writes a closed, indexed copy beside the torn bag.
"""

from __future__ import annotations

import logging
import math
import os
import struct
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from interfaces.stretch.room import Room
from interfaces.types import OdometrySample, Pose2D, Velocity
from study.bag_scene import MAP_FRAME, SceneBuilder, map_to_odom
from study.errors import DataRefusalError, StorageError
from study.timebase import TimeBase

__all__ = ["BAG_VERSION", "LATCHED", "TOPICS", "BagMessage", "BagRecorder", "is_complete", "read_bag", "recover_bag"]

log = logging.getLogger(__name__)

#: topic -> ROS 2 message type.
TOPICS: dict[str, str] = {
    "/stretch/cmd_vel": "geometry_msgs/msg/Twist",
    "/odom": "nav_msgs/msg/Odometry",
    "/tacnav/intent": "std_msgs/msg/String",
    "/tacnav/tactile": "std_msgs/msg/Float32MultiArray",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/tacnav/room": "visualization_msgs/msg/MarkerArray",
    "/tacnav/tactile/image": "sensor_msgs/msg/Image",
    "/joy": "sensor_msgs/msg/Joy",
    "/mode": "std_msgs/msg/String",
    "/is_runstopped": "std_msgs/msg/Bool",
}
#: Written once and offered transient-local (latched), as tf2 and RViz/Foxglove expect of them.
LATCHED = frozenset({"/tf_static", "/tacnav/room"})
BAG_VERSION: Literal[8] = 8  # rosbag2 metadata version: read by Humble and Jazzy (see the module docstring)


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _connections(writer: Any, typestore: Any) -> dict[str, Any]:
    """One connection per topic of :data:`TOPICS`; the :data:`LATCHED` ones offered transient-local."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    never = QosTime(sec=2147483647, nsec=4294967295)  # rosbag2's "infinite" (the QoS defaults)
    latched = Qos(history=QosHistory.KEEP_LAST, depth=1, reliability=QosReliability.RELIABLE,
                  durability=QosDurability.TRANSIENT_LOCAL, deadline=never, lifespan=never,
                  liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=never,
                  avoid_ros_namespace_conventions=False)
    return {topic: writer.add_connection(topic, msgtype, typestore=typestore,
                                         offered_qos_profiles=[latched] if topic in LATCHED else ())
            for topic, msgtype in TOPICS.items()}


class BagRecorder:
    """Record one condition's bag.

    Parameters
    ----------
    path : Path
        The bag folder to create (``sub-<ID>_cond-<c>_bag``); must not exist.
    frame_id : str
        Odometry frame (``child_frame_id`` is ``base_link``).
    time_base : TimeBase, optional
        The trial's time base; else set it with :meth:`set_time_base` before
        the first message (a trial does, at its start).
    room : Room, optional
        The study room: with it the bag holds the TF tree ``map -> odom ->
        base_link`` (``map`` anchored so that the first odometry pose is the
        room's start pose) and the room as markers (``study.bag_scene``).

    Raises
    ------
    DataRefusalError
        If the folder exists (a bag is never overwritten).
    StorageError
        If it cannot be made.
    """

    def __init__(self, path: str | Path, frame_id: str = "odom", time_base: TimeBase | None = None,
                 room: Room | None = None) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        if self.path.exists():
            raise DataRefusalError(f"bag {str(self.path)!r} already exists: a bag is never overwritten")
        self._ts = _typestore()
        self._frame_id = frame_id
        self.time_base: TimeBase | None = None
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        try:
            self._writer.open()
        except OSError as exc:
            raise StorageError(f"cannot create bag {str(self.path)!r}: {exc.strerror or exc}") from exc
        self._conn = _connections(self._writer, self._ts)
        self._scene, self._room, self._anchored = SceneBuilder(self._ts), room, False
        t = self._ts.types
        self._Twist, self._Vector3 = t["geometry_msgs/msg/Twist"], t["geometry_msgs/msg/Vector3"]
        self._Odometry, self._Header = t["nav_msgs/msg/Odometry"], t["std_msgs/msg/Header"]
        self._Time = t["builtin_interfaces/msg/Time"]
        self._PoseCov, self._Pose = t["geometry_msgs/msg/PoseWithCovariance"], t["geometry_msgs/msg/Pose"]
        self._Point, self._Quat = t["geometry_msgs/msg/Point"], t["geometry_msgs/msg/Quaternion"]
        self._TwistCov = t["geometry_msgs/msg/TwistWithCovariance"]
        self._String = t["std_msgs/msg/String"]
        self._F32, self._Layout, self._Dim = (
            t["std_msgs/msg/Float32MultiArray"],
            t["std_msgs/msg/MultiArrayLayout"],
            t["std_msgs/msg/MultiArrayDimension"],
        )
        self._layout = self._Layout(
            dim=[self._Dim(label="rows", size=11, stride=55), self._Dim(label="cols", size=5, stride=5)], data_offset=0
        )
        self._cov = np.zeros(36, dtype=np.float64)
        self.closed = False
        if time_base is not None:
            self.set_time_base(time_base)

    def set_time_base(self, time_base: TimeBase) -> None:
        """Fix the trial's time base (once); it is kept in the bag's custom data."""
        if self.time_base is not None and self.time_base != time_base:
            raise StorageError(f"bag {str(self.path)!r} already has its time base: one offset per trial")
        self.time_base = time_base
        self._writer.set_custom_data("tacnav.clock", time_base.clock)
        self._writer.set_custom_data("tacnav.clock_offset_ns", str(time_base.offset_ns))

    def _ros_ns(self, t: float) -> int:
        if self.time_base is None:
            raise StorageError(f"bag {str(self.path)!r} has no time base: set_time_base() before writing")
        return self.time_base.ros_ns(t)

    def write_message(self, topic: str, t: float, msg: Any) -> None:
        """Write ``msg`` (a rosbags message of ``TOPICS[topic]``) at trial time ``t`` (s)."""
        data = self._ts.serialize_cdr(msg, TOPICS[topic])
        try:
            self._writer.write(self._conn[topic], self._ros_ns(t), data)
        except OSError as exc:
            raise StorageError(f"cannot write bag {str(self.path)!r}: {exc.strerror or exc}") from exc

    def _twist(self, linear: float, angular: float) -> Any:
        return self._Twist(linear=self._Vector3(x=linear, y=0.0, z=0.0), angular=self._Vector3(x=0.0, y=0.0, z=angular))

    def write_command(self, t: float, velocity: Velocity) -> None:
        """``/stretch/cmd_vel`` at time ``t`` (s): what left the safety gate."""
        self.write_message("/stretch/cmd_vel", t, self._twist(float(velocity.linear), float(velocity.angular)))

    def write_odometry(self, t: float, odom: OdometrySample) -> None:
        """``/odom`` at time ``t`` (s): the robot's own stamp when it sent one, else ``odom.t`` in ROS time."""
        ns = odom.stamp_ns if odom.stamp_ns is not None else self._ros_ns(odom.t)
        half = 0.5 * float(odom.yaw)
        msg = self._Odometry(
            header=self._Header(stamp=self._Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=self._frame_id),
            child_frame_id="base_link",
            pose=self._PoseCov(
                pose=self._Pose(
                    position=self._Point(x=float(odom.x), y=float(odom.y), z=0.0),
                    orientation=self._Quat(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)),
                ),
                covariance=self._cov,
            ),
            twist=self._TwistCov(twist=self._twist(float(odom.linear), float(odom.angular)), covariance=self._cov),
        )
        self.write_message("/odom", t, msg)
        if self._room is None:
            return
        pose = Pose2D(float(odom.x), float(odom.y), float(odom.yaw))
        if not self._anchored:  # the first pose is the room's start (as the trial loop places the trajectory)
            self._anchored = True
            anchor = map_to_odom(self._room.start, pose)
            self.write_message("/tf_static", t, self._scene.transforms(ns, (MAP_FRAME, self._frame_id, anchor)))
            self.write_message("/tacnav/room", t, self._scene.room_markers(self._room, ns))
        self.write_message("/tf", t, self._scene.transforms(ns, (self._frame_id, "base_link", pose)))

    def write_intent(self, t: float, intent: str) -> None:
        """``/tacnav/intent``: the emitted intent (or voice command) as text."""
        self.write_message("/tacnav/intent", t, self._String(data=str(intent)))

    def write_tactile(self, t: float, taxels: NDArray[np.floating]) -> None:
        """``/tacnav/tactile``: one (11, 5) frame, row-major float32."""
        data = np.ascontiguousarray(taxels, dtype=np.float32).reshape(-1)
        if data.size != 55:
            raise ValueError(f"tactile frame has {data.size} values, expected 55 (11 x 5)")
        self.write_message("/tacnav/tactile", t, self._F32(layout=self._layout, data=data))
        self.write_message("/tacnav/tactile/image", t, self._scene.tactile_image(taxels, self._ros_ns(t)))

    def write_joy(self, t: float, axes: Sequence[float]) -> None:
        """``/joy``: the joystick's axes as read (-1..1), header stamped at ``t``."""
        self.write_message("/joy", t, self._scene.joy([float(a) for a in axes], self._ros_ns(t)))

    def write_robot_state(self, t: float, *, mode: str | None = None, runstopped: bool | None = None) -> None:
        """The driver's ``/mode`` and ``/is_runstopped``, as the link saw them."""
        if mode is not None:
            self.write_message("/mode", t, self._String(data=str(mode)))
        if runstopped is not None:
            self.write_message("/is_runstopped", t, self._ts.types["std_msgs/msg/Bool"](data=bool(runstopped)))

    def boundary(self) -> None:
        """A task boundary: put everything written so far into a chunk on disk (fsync)."""
        storage = getattr(self._writer, "storage", None)
        if storage is None or self.closed:
            return
        try:
            if storage.chunk.bio.tell():
                storage.close_chunk()
            storage.bio.flush()
            os.fsync(storage.bio.fileno())
        except OSError as exc:
            raise StorageError(f"cannot write bag {str(self.path)!r}: {exc.strerror or exc}") from exc

    def close(self) -> None:
        """Write the summary and ``metadata.yaml``; the bag is then complete."""
        if self.closed:
            return
        try:
            self._writer.close()
        except OSError as exc:
            raise StorageError(f"cannot close bag {str(self.path)!r}: {exc.strerror or exc}") from exc
        self.closed = True

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class BagMessage(NamedTuple):
    """One message read back: topic, log time (ns), ROS type, raw CDR bytes."""

    topic: str
    log_time: int
    msgtype: str
    data: bytes


def _mcap_file(bag_dir: Path) -> Path:
    files = sorted(bag_dir.glob("*.mcap"))
    if len(files) != 1:
        raise StorageError(f"bag {str(bag_dir)!r} holds {len(files)} .mcap files, expected 1")
    return files[0]


def _stream(mcap_path: Path) -> Iterator[BagMessage]:
    """Every message of an MCAP file in file order, stopping quietly at a torn tail."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    channels: dict[int, tuple[str, str]] = {}
    schemas: dict[int, str] = {}
    with mcap_path.open("rb") as f:
        reader = StreamReader(f, skip_magic=False)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    channels[record.id] = (record.topic, schemas.get(record.schema_id, ""))
                elif isinstance(record, Message):
                    topic, msgtype = channels[record.channel_id]
                    yield BagMessage(topic, record.log_time, msgtype, bytes(record.data))
        except (McapError, struct.error, EOFError) as exc:  # a torn record ends the readable part
            log.info("%s ends in a torn record (%s): stopping there", mcap_path.name, type(exc).__name__)


def read_bag(bag_dir: str | Path) -> list[BagMessage]:
    """All messages of a bag (complete or torn), read with the ``mcap`` library."""
    return list(_stream(_mcap_file(Path(bag_dir))))


def is_complete(bag_dir: str | Path) -> bool:
    """True when the bag was closed: ``metadata.yaml`` exists and the MCAP ends with its magic."""
    bag_dir = Path(bag_dir)
    if not (bag_dir / "metadata.yaml").exists():
        return False
    with _mcap_file(bag_dir).open("rb") as f:
        f.seek(-8, os.SEEK_END)
        return f.read(8) == b"\x89MCAP0\r\n"


def recover_bag(bag_dir: str | Path, out_dir: str | Path | None = None, time_base: TimeBase | None = None) -> Path:
    """Write a closed, indexed copy of a torn bag (the torn one is left as it is).

    Parameters
    ----------
    bag_dir : Path
        A bag folder whose writer was killed (no ``metadata.yaml``, torn MCAP).
    out_dir : Path, optional
        Where to write the copy; default ``<bag_dir>-recovered`` beside it.
    time_base : TimeBase, optional
        The trial's time base (its ``trial_start`` event), kept in the copy's
        custom data as the original's would have been.

    Returns
    -------
    Path
        The recovered bag folder (``bag_dir`` itself if it was complete).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    bag_dir = Path(bag_dir)
    if is_complete(bag_dir):
        return bag_dir
    out = Path(out_dir) if out_dir is not None else bag_dir.with_name(bag_dir.name + "-recovered")
    ts = _typestore()
    messages = read_bag(bag_dir)
    with Writer(out, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP) as writer:
        if time_base is not None:
            writer.set_custom_data("tacnav.clock", time_base.clock)
            writer.set_custom_data("tacnav.clock_offset_ns", str(time_base.offset_ns))
        conns = _connections(writer, ts)
        for m in messages:
            writer.write(conns[m.topic], m.log_time, m.data)
    log.info("recovered %d messages of %s into %s", len(messages), bag_dir.name, out.name)
    return out
