"""Where the simulated participant goes next: the protocol's route, the pickup, getting away from walls."""

from __future__ import annotations

import math
from typing import Any

from interfaces.types import Pose2D
from study.sim.model import ParticipantModel, wrap_angle

__all__ = ["Navigator"]


class Navigator:
    """Where to go next and what to do about it (shared by every condition).

    Parameters
    ----------
    protocol : study.protocol.Protocol
    model : ParticipantModel
    """

    def __init__(self, protocol: Any, model: ParticipantModel) -> None:
        from interfaces.stretch.room import Room

        self.room = Room.from_mapping(protocol.raw)
        self.recovering = 0  # +1 / -1: turning in place left / right, away from a wall; 0: not
        room = protocol.section("room")
        task = protocol.task
        self.model = model
        table = (float(room["table_stop"][0]), float(room["table_stop"][1]))
        start = (float(room["start"][0]), float(room["start"][1]))
        self.table_radius = float(room["table_radius"])
        self.start_radius = float(room["start_radius"])
        self.waypoint_radius = task.waypoint_radius
        self.pickup_s = task.pickup_s
        self._out = [*task.route_out, table]
        self._back = [*task.route_back, start]
        self.leg = "out"  # out -> pickup -> back -> done
        self._targets = list(self._out)
        self._pickup_since: float | None = None
        self.turning = False

    @property
    def target(self) -> tuple[float, float] | None:
        return self._targets[0] if self._targets else None

    def _final_radius(self) -> float:
        return self.model.arrive_fraction * (self.table_radius if self.leg == "out" else self.start_radius)

    def decide(self, now: float, pose: Pose2D, speed: float) -> tuple[str, float, list[str]]:
        """(action, bearing error in rad, phases marked) for the robot at ``pose``.

        ``action`` is "forward", "turn_left", "turn_right" or "stop".
        """
        marks: list[str] = []
        if self.leg == "pickup":
            if self._pickup_since is None and abs(speed) < self.model.stopped_speed:
                self._pickup_since = now
            if self._pickup_since is not None and now - self._pickup_since >= self.pickup_s:
                marks.append("picked_bottle")
                self.leg = "back"
                self._targets = list(self._back)
            else:
                return "stop", 0.0, marks
        if self.leg == "done" or self.target is None:
            return "stop", 0.0, marks
        while True:
            tx, ty = self._targets[0]  # not empty: checked above, and only a via point (never the last) is popped
            dist = math.hypot(tx - pose.x, ty - pose.y)
            last = len(self._targets) == 1
            if last and dist < self._final_radius():
                self.turning = False
                if self.leg == "out":
                    self.leg = "pickup"
                else:
                    self.leg = "done"
                return "stop", 0.0, marks
            if not last and dist < self.waypoint_radius:
                self._targets.pop(0)
                continue
            break
        bearing = wrap_angle(math.atan2(ty - pose.y, tx - pose.x) - pose.yaw)
        m = self.model
        recovery = self._wall_recovery(pose, speed)
        if recovery is not None:
            return recovery, (math.pi if recovery == "turn_left" else -math.pi), marks
        if abs(bearing) > m.turn_start_rad or (self.turning and abs(bearing) > m.turn_end_rad):
            self.turning = True
            if abs(bearing) > m.turn_in_place_rad and abs(speed) > m.stopped_speed:
                return "stop", bearing, marks
            return ("turn_left" if bearing > 0 else "turn_right"), bearing, marks
        self.turning = False
        return "forward", bearing, marks

    def _wall_recovery(self, pose: Pose2D, speed: float) -> str | None:
        """The action while getting away from a wall the robot touches, or None (navigate as usual)."""
        m = self.model
        clearance = self.room.clearance(pose)
        if not self.recovering:
            if clearance >= m.wall_contact_m:
                return None
            left = self.room.clearance((pose.x, pose.y, pose.yaw + m.wall_probe_rad))
            right = self.room.clearance((pose.x, pose.y, pose.yaw - m.wall_probe_rad))
            self.recovering = 1 if left >= right else -1
            self.turning = False
        ahead = self.room.clearance(
            (pose.x + m.wall_ahead_m * math.cos(pose.yaw), pose.y + m.wall_ahead_m * math.sin(pose.yaw), pose.yaw)
        )
        if clearance >= m.wall_clear_m and ahead >= m.wall_contact_m:
            self.recovering = 0
            return None
        if abs(speed) > m.stopped_speed:
            return "stop"
        return "turn_left" if self.recovering > 0 else "turn_right"
