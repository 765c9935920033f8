"""The room map of the experimenter console: geometry only, no drawing.

:class:`RoomView` is the room as the console draws it, built by
:func:`room_view` from the protocol's ``[room]`` table or from an
``interfaces.stretch.room.Room``; :class:`MapTransform` maps metres (y up)
to pixels (y down).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from study.ui.draw import Rect

__all__ = ["MapTransform", "RoomView", "footprint_corners", "room_view"]


@dataclass(frozen=True, slots=True)
class RoomView:
    """The room as the console draws it (m, rad; x right, y up on screen).

    Attributes
    ----------
    size : (float, float)
        Room extent in x and y, m.
    obstacles : tuple of (x_min, y_min, x_max, y_max)
        Axis-aligned rectangles, m.
    start : (float, float, float)
        Start pose x, y, yaw.
    start_radius : float
        Radius of the start area, m.
    table_stop : (float, float)
        Where the robot stops at the table, m.
    table_radius : float
        Radius of the table area, m.
    footprint : (float, float)
        Robot base length (along its heading) and width, m.
    """

    size: tuple[float, float]
    obstacles: tuple[tuple[float, float, float, float], ...]
    start: tuple[float, float, float]
    start_radius: float
    table_stop: tuple[float, float]
    table_radius: float
    footprint: tuple[float, float] = (0.34, 0.33)


def room_view(room: Mapping[str, Any] | Any, footprint: Sequence[float] | None = None) -> RoomView:
    """Build a :class:`RoomView` from the protocol's ``[room]`` table or a room object.

    Parameters
    ----------
    room : mapping or object
        The ``[room]`` table (keys ``size``, ``obstacles``, ``start``,
        ``start_radius``, ``table_stop``, ``table_radius``), or an object
        with attributes of those names (such as ``interfaces.stretch.room.Room``).
    footprint : (float, float), optional
        Robot length and width, m (the protocol's ``[robot].footprint``);
        by default the room object's ``footprint``, else 0.34 x 0.33 m.

    Raises
    ------
    ValueError
        Naming the missing or malformed field.
    """
    if isinstance(room, RoomView):
        return room

    def get(name: str) -> Any:
        value = room.get(name) if isinstance(room, Mapping) else getattr(room, name, None)
        if value is None:
            raise ValueError(f"room {room!r} has no {name!r}; expected the protocol's [room] fields")
        return value

    if footprint is None and not isinstance(room, Mapping):
        footprint = getattr(room, "footprint", None)
    try:
        boxes = [tuple(float(v) for v in box) for box in get("obstacles")]
        if any(len(box) != 4 for box in boxes):
            raise ValueError("an obstacle is not 4 numbers")
        obstacles = tuple((box[0], box[1], box[2], box[3]) for box in boxes)
        start = tuple(float(v) for v in get("start"))
        view = RoomView(
            size=(float(get("size")[0]), float(get("size")[1])),
            obstacles=obstacles,
            start=(start[0], start[1], start[2] if len(start) > 2 else 0.0),
            start_radius=float(get("start_radius")),
            table_stop=(float(get("table_stop")[0]), float(get("table_stop")[1])),
            table_radius=float(get("table_radius")),
            footprint=(float(footprint[0]), float(footprint[1])) if footprint else (0.34, 0.33),
        )
    except (TypeError, IndexError, ValueError) as exc:
        if isinstance(exc, ValueError) and "expected the protocol" in str(exc):
            raise
        raise ValueError(f"room {room!r} is malformed ({exc}); expected the protocol's [room] fields") from exc
    return view


class MapTransform(NamedTuple):
    """World (m, y up) to screen (pixels, y down) for a room drawn in a rectangle."""

    origin_x: float
    origin_y: float
    scale: float

    @classmethod
    def fit(cls, room_size: tuple[float, float], rect: Rect, margin: int = 10) -> MapTransform:
        """The transform that fits ``room_size`` (m) in ``rect`` (pixels): centred across, at the top."""
        scale = min((rect.w - 2 * margin) / room_size[0], (rect.h - 2 * margin) / room_size[1])
        x0 = rect.x + (rect.w - scale * room_size[0]) / 2
        y0 = rect.y + margin + scale * room_size[1]
        return cls(x0, y0, scale)

    def __call__(self, x: float, y: float) -> tuple[int, int]:
        """Screen pixel of world point ``(x, y)``, m."""
        return round(self.origin_x + self.scale * x), round(self.origin_y - self.scale * y)


def footprint_corners(pose: tuple[float, float, float], footprint: tuple[float, float]) -> NDArray[np.float64]:
    """The four corners (4, 2) of a robot footprint (length, width) at ``pose`` (x, y, yaw), m."""
    x, y, yaw = pose
    half_l, half_w = footprint[0] / 2, footprint[1] / 2
    local = np.array([[half_l, half_w], [half_l, -half_w], [-half_l, -half_w], [-half_l, half_w]])
    c, s = math.cos(yaw), math.sin(yaw)
    corners: NDArray[np.float64] = local @ np.array([[c, s], [-s, c]]) + np.array([x, y])
    return corners
