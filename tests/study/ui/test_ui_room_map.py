"""Room map geometry of the console: plain values, no display."""

from __future__ import annotations

import math

import numpy as np
import pytest

from interfaces.stretch.room import Room
from study.ui import draw
from study.ui.room_map import MapTransform, footprint_corners, room_view


def test_room_view_from_the_protocol_table_and_from_a_room(protocol) -> None:
    from_table = room_view(protocol["room"], protocol["robot"]["footprint"])
    assert from_table.size == (7.0, 4.0)
    assert from_table.obstacles[0] == (3.3, 0.0, 3.7, 1.8)
    assert from_table.start == pytest.approx((6.2, 1.0, math.pi))
    room = Room.from_mapping(protocol)
    assert room_view(room) == from_table


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"table_radius": None}, r"has no 'table_radius'; expected the protocol's \[room\] fields"),
        ({"obstacles": [[1, 2, 3]]}, r"is malformed \(an obstacle is not 4 numbers\)"),
        ({"size": "big"}, r"is malformed"),
    ],
)
def test_room_view_errors(protocol, change, match) -> None:
    table = dict(protocol["room"])
    table.update(change)
    with pytest.raises(ValueError, match=match):
        room_view(table)


def test_map_transform_flips_y_and_fits() -> None:
    to_px = MapTransform.fit((7.0, 4.0), draw.Rect(100, 50, 720, 420), margin=10)
    assert to_px.scale == pytest.approx(100.0)  # (720 - 20) / 7 < (420 - 20) / 4
    assert to_px(0.0, 0.0) == (110, 460)  # bottom left of the room
    assert to_px(7.0, 4.0) == (810, 60)  # top right


def test_footprint_corners_rotate_with_the_heading() -> None:
    corners = footprint_corners((1.0, 2.0, math.pi / 2), (0.4, 0.2))
    # Facing +y: the front corners are 0.2 m ahead (y + 0.2), half-width 0.1 m to each side.
    np.testing.assert_allclose(corners, [[0.9, 2.2], [1.1, 2.2], [1.1, 1.8], [0.9, 1.8]], atol=1e-12)
