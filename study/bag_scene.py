"""What a bag needs for Foxglove's 3D panel and ``ros2 bag``: frames, the room, images, the joystick.

Message builders over rosbags' typestore (ROS 2 Humble definitions), used by
:class:`study.bag.BagRecorder`:

- the TF tree ``map -> odom -> base_link``: ``map`` is the room of the
  protocol's ``[room]`` (origin at a corner), ``odom`` the robot's odometry
  frame, anchored so that the trial's first odometry pose is the room's start
  pose (as the trial loop places the trajectory);
- the room as a ``visualization_msgs/msg/MarkerArray`` in ``map``: the walls,
  the obstacles (passage walls, the table), the start area with its heading
  and the table stop, each with a label;
- a tactile frame as a ``sensor_msgs/msg/Image``: 11 rows x 5 columns,
  ``32FC1``, row-major as on the wire;
- the joystick's axes as ``sensor_msgs/msg/Joy``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from interfaces.stretch.kinematics import compose, relative
from interfaces.stretch.room import Room
from interfaces.types import Pose2D

__all__ = ["MAP_FRAME", "SKIN_FRAME", "SceneBuilder", "map_to_odom"]

MAP_FRAME = "map"
SKIN_FRAME = "tactile_skin"
_WALL_HEIGHT = 1.0  # m, drawn height of walls and obstacles
_WALL_THICKNESS = 0.05  # m


def map_to_odom(start: Pose2D, first_odometry: Pose2D) -> Pose2D:
    """The ``map -> odom`` transform that puts ``first_odometry`` at the room's ``start``.

    ``map_to_odom ∘ odom_pose`` is the room pose of an odometry pose, the same
    as :meth:`interfaces.stretch.room.Room.locate` with that origin.
    """
    return compose(start, relative(first_odometry, Pose2D(0.0, 0.0, 0.0)))


class SceneBuilder:
    """Builds the scene's messages from one typestore.

    Parameters
    ----------
    typestore : rosbags Typestore
        ROS 2 Humble message definitions.
    """

    def __init__(self, typestore: Any) -> None:
        t = typestore.types
        self._t = t
        self._header, self._time = t["std_msgs/msg/Header"], t["builtin_interfaces/msg/Time"]

    # -- basics ---------------------------------------------------------------

    def header(self, stamp_ns: int, frame_id: str) -> Any:
        """A ``std_msgs/msg/Header`` at ``stamp_ns`` (ns) in ``frame_id``."""
        return self._header(stamp=self._time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=frame_id)

    def _quat(self, yaw: float) -> Any:
        half = 0.5 * yaw
        return self._t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))

    def _pose(self, x: float, y: float, z: float, yaw: float = 0.0) -> Any:
        t = self._t
        return t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=x, y=y, z=z),
                                          orientation=self._quat(yaw))

    def _vec(self, x: float, y: float, z: float) -> Any:
        return self._t["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    # -- TF -------------------------------------------------------------------

    def transforms(self, stamp_ns: int, *links: tuple[str, str, Pose2D]) -> Any:
        """A ``tf2_msgs/msg/TFMessage`` of planar transforms ``(parent, child, pose)``."""
        t = self._t
        stamped = [
            t["geometry_msgs/msg/TransformStamped"](
                header=self.header(stamp_ns, parent),
                child_frame_id=child,
                transform=t["geometry_msgs/msg/Transform"](
                    translation=self._vec(float(pose.x), float(pose.y), 0.0), rotation=self._quat(float(pose.yaw))
                ),
            )
            for parent, child, pose in links
        ]
        return t["tf2_msgs/msg/TFMessage"](transforms=stamped)

    # -- the room -------------------------------------------------------------

    def _marker(self, stamp_ns: int, ns: str, marker_id: int, kind: int, pose: Any, scale: tuple[float, float, float],
                rgba: tuple[float, float, float, float], text: str = "", points: list[Any] | None = None) -> Any:
        t = self._t
        marker_type = t["visualization_msgs/msg/Marker"]
        return marker_type(
            header=self.header(stamp_ns, MAP_FRAME), ns=ns, id=marker_id, type=kind, action=marker_type.ADD,
            pose=pose, scale=self._vec(*scale), color=t["std_msgs/msg/ColorRGBA"](r=rgba[0], g=rgba[1], b=rgba[2],
                                                                                  a=rgba[3]),
            lifetime=t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
            points=points or [], colors=[], texture_resource="",
            texture=t["sensor_msgs/msg/CompressedImage"](header=self.header(0, ""), format="",
                                                         data=np.zeros(0, dtype=np.uint8)),
            uv_coordinates=[], text=text, mesh_resource="",
            mesh_file=t["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8)),
            mesh_use_embedded_materials=False,
        )

    def room_markers(self, room: Room, stamp_ns: int) -> Any:
        """The room as a ``visualization_msgs/msg/MarkerArray`` in ``map`` (latched by its QoS)."""
        t = self._t
        marker = t["visualization_msgs/msg/Marker"]
        point = t["geometry_msgs/msg/Point"]
        width, depth = room.size
        grey, wall = (0.55, 0.55, 0.6, 1.0), (0.35, 0.35, 0.4, 1.0)
        corners = [(0.0, 0.0), (width, 0.0), (width, depth), (0.0, depth), (0.0, 0.0)]
        markers = [self._marker(stamp_ns, "walls", 0, marker.LINE_STRIP, self._pose(0.0, 0.0, 0.0),
                                (_WALL_THICKNESS, 0.0, 0.0), wall,
                                points=[point(x=x, y=y, z=0.0) for x, y in corners])]
        for i, rect in enumerate(room.obstacles):
            cx, cy = (rect.x_min + rect.x_max) / 2, (rect.y_min + rect.y_max) / 2
            markers.append(self._marker(stamp_ns, "obstacles", i, marker.CUBE, self._pose(cx, cy, _WALL_HEIGHT / 2),
                                        (rect.x_max - rect.x_min, rect.y_max - rect.y_min, _WALL_HEIGHT), grey))
        start, (tx, ty) = room.start, room.table_stop
        markers += [
            self._marker(stamp_ns, "start", 0, marker.CYLINDER, self._pose(start.x, start.y, 0.005),
                         (2 * room.start_radius, 2 * room.start_radius, 0.01), (0.2, 0.5, 1.0, 0.35)),
            self._marker(stamp_ns, "start", 1, marker.ARROW, self._pose(start.x, start.y, 0.02, start.yaw),
                         (0.5, 0.06, 0.06), (0.2, 0.5, 1.0, 1.0)),
            self._marker(stamp_ns, "start", 2, marker.TEXT_VIEW_FACING, self._pose(start.x, start.y, 0.4),
                         (0.0, 0.0, 0.2), (1.0, 1.0, 1.0, 1.0), text="start"),
            self._marker(stamp_ns, "table_stop", 0, marker.CYLINDER, self._pose(tx, ty, 0.005),
                         (2 * room.table_radius, 2 * room.table_radius, 0.01), (0.2, 0.8, 0.3, 0.35)),
            self._marker(stamp_ns, "table_stop", 1, marker.TEXT_VIEW_FACING, self._pose(tx, ty, 0.4),
                         (0.0, 0.0, 0.2), (1.0, 1.0, 1.0, 1.0), text="table stop"),
        ]
        return t["visualization_msgs/msg/MarkerArray"](markers=markers)

    # -- sensors --------------------------------------------------------------

    def tactile_image(self, taxels: NDArray[np.floating], stamp_ns: int) -> Any:
        """One tactile frame as a ``sensor_msgs/msg/Image``: 11 x 5, ``32FC1``, little-endian, row-major."""
        values = np.ascontiguousarray(taxels, dtype="<f4")
        if values.shape != (11, 5):
            raise ValueError(f"tactile frame has shape {values.shape}, expected (11, 5)")
        return self._t["sensor_msgs/msg/Image"](
            header=self.header(stamp_ns, SKIN_FRAME), height=11, width=5, encoding="32FC1", is_bigendian=0,
            step=5 * 4, data=np.frombuffer(values.tobytes(), dtype=np.uint8))

    def joy(self, axes: list[float], stamp_ns: int) -> Any:
        """The joystick's axes (as read, -1..1) as ``sensor_msgs/msg/Joy``; no buttons."""
        return self._t["sensor_msgs/msg/Joy"](header=self.header(stamp_ns, "joystick"),
                                              axes=np.asarray(axes, dtype=np.float32),
                                              buttons=np.zeros(0, dtype=np.int32))
