"""The study room as data: walls, obstacles, the start area and the table stop.

Built from the protocol's ``[room]`` and ``[robot]`` tables (see
``protocols/pilot.toml``). The same :class:`Room` serves the live simulation
(collision and near-miss detection against the robot's footprint, which task
waypoint the robot is at) and the analysis (post-hoc collisions, drawing the
map).

Coordinates: x, y in m in the room frame (origin at a corner, the room spans
``0..size[0]`` by ``0..size[1]``), yaw in rad counter-clockwise from +x.
Obstacles are axis-aligned rectangles; the footprint is a rectangle centred on
the robot's pose, its length along the heading.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from interfaces.stretch.kinematics import compose, relative
from interfaces.types import Pose2D

__all__ = ["Rect", "Room", "Waypoint"]

_ORIGIN = Pose2D(0.0, 0.0, 0.0)


class Rect(NamedTuple):
    """An axis-aligned rectangle, m."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    def corners(self) -> NDArray[np.float64]:
        """The four corners, shape (4, 2), counter-clockwise from (x_min, y_min)."""
        return np.array(
            [[self.x_min, self.y_min], [self.x_max, self.y_min], [self.x_max, self.y_max], [self.x_min, self.y_max]]
        )


Waypoint = str
"""``"start"``, ``"table"`` or ``""`` (anywhere else)."""


def _pair(table: Mapping[str, Any], key: str, n: int, where: str) -> tuple[float, ...]:
    value = table.get(key)
    try:
        if value is None or isinstance(value, str):
            raise TypeError(value)
        values = tuple(float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"[{where}] {key} = {value!r}: expected a list of {n} numbers") from exc
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ValueError(f"[{where}] {key} = {value!r}: expected a list of {n} finite numbers")
    return values


def _number(table: Mapping[str, Any], key: str, where: str) -> float:
    value = table.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
        raise ValueError(f"[{where}] {key} = {value!r}: expected a non-negative number")
    return float(value)


def _point_box(px: float, py: float, hx: float, hy: float) -> float:
    """Distance from point (px, py) to the box |x| <= hx, |y| <= hy (0 inside), m."""
    return math.hypot(max(abs(px) - hx, 0.0), max(abs(py) - hy, 0.0))


def _footprint_rect(
    x: float, y: float, c: float, s: float, hl: float, hw: float, rect: Rect
) -> float:
    """Signed distance between a footprint (centre x, y; heading cos c, sin s;
    half length hl, half width hw) and an axis-aligned rectangle, m.

    Positive: the gap. Negative: minus the smallest overlap over the four
    separating axes (both rectangles' edge normals).
    """
    rx, ry = (rect.x_min + rect.x_max) / 2, (rect.y_min + rect.y_max) / 2
    ex, ey = (rect.x_max - rect.x_min) / 2, (rect.y_max - rect.y_min) / 2
    dx, dy = rx - x, ry - y
    # Separating axes: x, y (the rectangle's), heading and its normal (the footprint's).
    overlaps = (
        ex + hl * abs(c) + hw * abs(s) - abs(dx),
        ey + hl * abs(s) + hw * abs(c) - abs(dy),
        hl + ex * abs(c) + ey * abs(s) - abs(dx * c + dy * s),
        hw + ex * abs(s) + ey * abs(c) - abs(-dx * s + dy * c),
    )
    if min(overlaps) > 0.0:
        return -min(overlaps)
    # Disjoint convex polygons: the gap is a vertex of one to the other.
    best = math.inf
    for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        fx, fy = x + c * sx * hl - s * sy * hw, y + s * sx * hl + c * sy * hw
        best = min(best, _point_box(fx - rx, fy - ry, ex, ey))
        qx, qy = rx + sx * ex - x, ry + sy * ey - y
        best = min(best, _point_box(c * qx + s * qy, -s * qx + c * qy, hl, hw))
    return best


@dataclass(frozen=True)
class Room:
    """The room of a study, seen from above.

    Attributes
    ----------
    size : tuple of float
        ``(width, depth)``: the room spans x in 0..width, y in 0..depth, m.
    obstacles : tuple of Rect
        Walls inside the room and furniture, m.
    start : Pose2D
        Where and how the robot starts (and must return to).
    start_radius : float
        The start area: within this distance of ``start``, m.
    table_stop : tuple of float
        ``(x, y)`` where the robot stops to pick up the bottle, m.
    table_radius : float
        "At the table": within this distance of ``table_stop``, m.
    near_miss_m : float
        Clearance below this (and above zero) is a near miss, m.
    footprint : tuple of float
        ``(length, width)`` of the robot's base, m, centred on its pose.
    """

    size: tuple[float, float]
    obstacles: tuple[Rect, ...]
    start: Pose2D
    start_radius: float
    table_stop: tuple[float, float]
    table_radius: float
    near_miss_m: float
    footprint: tuple[float, float]

    @classmethod
    def from_mapping(cls, protocol: Mapping[str, Any]) -> Room:
        """Build the room from a parsed protocol holding ``[room]`` and ``[robot]`` tables.

        Raises
        ------
        ValueError
            Naming the table, key and bad value, if anything is missing or malformed.
        """
        try:
            room, robot = protocol["room"], protocol["robot"]
        except KeyError as exc:
            raise ValueError(f"the protocol needs a [{exc.args[0]}] table for the room model") from exc
        width, depth = _pair(room, "size", 2, "room")
        start = Pose2D(*_pair(room, "start", 3, "room"))
        obstacles = []
        for i, raw in enumerate(room.get("obstacles", [])):
            rect = Rect(*_pair({"obstacle": raw}, "obstacle", 4, f"room.obstacles[{i}]"))
            if rect.x_min >= rect.x_max or rect.y_min >= rect.y_max:
                raise ValueError(f"[room] obstacles[{i}] = {raw!r}: expected [x_min, y_min, x_max, y_max]")
            obstacles.append(rect)
        length, width_fp = _pair(robot, "footprint", 2, "robot")
        table_x, table_y = _pair(room, "table_stop", 2, "room")
        return cls(
            size=(width, depth),
            obstacles=tuple(obstacles),
            start=start,
            start_radius=_number(room, "start_radius", "room"),
            table_stop=(table_x, table_y),
            table_radius=_number(room, "table_radius", "room"),
            near_miss_m=_number(room, "near_miss_m", "room"),
            footprint=(length, width_fp),
        )

    # -- geometry -----------------------------------------------------------

    def footprint_corners(self, pose: Pose2D | Sequence[float]) -> NDArray[np.float64]:
        """Corners of the robot's footprint at ``pose``, shape (4, 2), m."""
        x, y, yaw = pose[0], pose[1], pose[2]
        half_l, half_w = self.footprint[0] / 2, self.footprint[1] / 2
        local = np.array([[-half_l, -half_w], [half_l, -half_w], [half_l, half_w], [-half_l, half_w]])
        c, s = math.cos(yaw), math.sin(yaw)
        corners: NDArray[np.float64] = local @ np.array([[c, s], [-s, c]]) + np.array([x, y])
        return corners

    def clearance(self, pose: Pose2D | Sequence[float]) -> float:
        """Smallest distance from the footprint to a wall or obstacle, m.

        Zero or negative means a collision (minus the overlap depth).
        """
        x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
        c, s = math.cos(yaw), math.sin(yaw)
        hl, hw = self.footprint[0] / 2, self.footprint[1] / 2
        # Walls: the footprint's extent along x and y against the room's bounds.
        ext_x, ext_y = hl * abs(c) + hw * abs(s), hl * abs(s) + hw * abs(c)
        best = min(x - ext_x, self.size[0] - x - ext_x, y - ext_y, self.size[1] - y - ext_y)
        # Obstacles farther than the footprint's circumradius plus the current
        # best cannot be nearer than it.
        reach = math.hypot(hl, hw)
        for rect in self.obstacles:
            dx = max(rect.x_min - x, 0.0, x - rect.x_max)
            dy = max(rect.y_min - y, 0.0, y - rect.y_max)
            if math.hypot(dx, dy) - reach >= best:
                continue
            best = min(best, _footprint_rect(x, y, c, s, hl, hw, rect))
        return best

    def collides(self, pose: Pose2D | Sequence[float]) -> bool:
        """True when the footprint touches or overlaps a wall or obstacle."""
        return self.clearance(pose) <= 0.0

    def locate(self, odom_pose: Pose2D, origin: Pose2D = _ORIGIN) -> Pose2D:
        """The robot's pose in the room from its odometry.

        Parameters
        ----------
        odom_pose : Pose2D
            The pose in the odometry frame.
        origin : Pose2D, optional
            The odometry pose recorded while the robot stood at :attr:`start`
            (default: the odometry frame starts at the start pose, as the
            ``sim`` link's does).
        """
        return compose(self.start, relative(origin, Pose2D(*odom_pose)))

    # -- task waypoints -----------------------------------------------------

    def in_start(self, pose: Pose2D | Sequence[float]) -> bool:
        """True when the robot's centre is in the start area."""
        return math.hypot(pose[0] - self.start.x, pose[1] - self.start.y) <= self.start_radius

    def at_table(self, pose: Pose2D | Sequence[float]) -> bool:
        """True when the robot's centre is at the table stop."""
        return math.hypot(pose[0] - self.table_stop[0], pose[1] - self.table_stop[1]) <= self.table_radius

    def waypoint(self, pose: Pose2D | Sequence[float]) -> Waypoint:
        """``"start"``, ``"table"`` or ``""`` for the robot at ``pose``."""
        if self.in_start(pose):
            return "start"
        if self.at_table(pose):
            return "table"
        return ""
