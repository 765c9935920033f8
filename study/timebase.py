"""One time base per trial: the trial clock (monotonic, or simulated) mapped to ROS time.

ROS time is nanoseconds since the Unix epoch, the wall clock (what rclpy's
``Clock`` gives a ROS 2 node). At a trial's start the trial clock and the wall
clock are read once, back to back, and their difference is the trial's one
``clock_offset_ns``, recorded in its ``trial_start`` event and in its bag's
custom data. Every record of the trial is then stamped from the trial clock
through it::

    ros_ns(t) = round(t * 1e9) + clock_offset_ns

so the bag's log times and message stamps, the trajectory's ``t_wall`` and the
events' ``t_wall`` agree to the nanosecond within a trial, line up with video
or any other recording on the wall clock, and never jump when NTP corrects
the wall clock mid-trial. The trial clock ``t`` (``t_mono``) stays the primary
stamp; ``t = (ros_ns - clock_offset_ns) / 1e9`` recovers it from a bag.
For a simulated trial (the demo) the offset is the wall clock at its start,
so its bag looks like a session recorded from then on in simulated time.
"""

from __future__ import annotations

import datetime as dt
import time
from dataclasses import dataclass
from typing import Any

from interfaces.clock import Clock, ManualClock

__all__ = ["TimeBase"]


@dataclass(frozen=True, slots=True)
class TimeBase:
    """The trial clock -> ROS time mapping of one trial.

    Attributes
    ----------
    offset_ns : int
        ROS time minus trial time at the trial's start, ns.
    clock : {"monotonic", "simulated"}
        What the trial clock is.
    """

    offset_ns: int
    clock: str = "monotonic"

    @classmethod
    def start(cls, clock: Clock) -> TimeBase:
        """Read ``clock`` and the wall clock once, back to back, and fix the offset."""
        t = clock.now()
        wall_ns = time.time_ns()
        kind = "simulated" if isinstance(clock, ManualClock) else "monotonic"
        return cls(wall_ns - round(t * 1e9), kind)

    def ros_ns(self, t: float) -> int:
        """ROS time (ns since the Unix epoch) of trial time ``t`` (s)."""
        return round(t * 1e9) + self.offset_ns

    def wall_s(self, t: float) -> float:
        """Wall-clock time of ``t`` in epoch seconds (float: about 0.2 us resolution today)."""
        return self.ros_ns(t) / 1e9

    def iso(self, t: float) -> str:
        """Wall-clock time of ``t``, ISO 8601 UTC with microseconds (the events' ``t_wall``)."""
        ns = self.ros_ns(t)
        stamp = dt.datetime.fromtimestamp(ns // 10**9, dt.timezone.utc).replace(microsecond=(ns % 10**9) // 1000)
        return stamp.isoformat(timespec="microseconds").replace("+00:00", "Z")

    def trial_time(self, ros_ns: int) -> float:
        """The trial time (s) of a ROS time stamp (ns): the inverse of :meth:`ros_ns`."""
        return (ros_ns - self.offset_ns) / 1e9

    def record(self) -> dict[str, Any]:
        """The fields the ``trial_start`` event carries: ``clock``, ``clock_offset_ns``."""
        return {"clock": self.clock, "clock_offset_ns": self.offset_ns}
