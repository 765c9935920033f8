"""One time base per trial: trial clock -> ROS time (ns since the Unix epoch)."""

from __future__ import annotations

import time

from interfaces.clock import ManualClock, MonotonicClock
from study.timebase import TimeBase


def test_mapping_by_hand() -> None:
    tb = TimeBase(offset_ns=1_765_000_000_000_000_000 - 86_400_123_456_789)  # uptime of a day and a bit
    assert tb.ros_ns(86_400.123456789) == 1_765_000_000_000_000_000
    assert tb.iso(86_400.123456789) == "2025-12-06T05:46:40.000000Z"
    assert tb.trial_time(tb.ros_ns(86_400.5)) == 86_400.5
    assert tb.wall_s(86_400.123456789) == 1_765_000_000.0
    assert tb.record() == {"clock": "monotonic", "clock_offset_ns": tb.offset_ns}


def test_start_reads_both_clocks_back_to_back() -> None:
    before = time.time_ns()
    tb = TimeBase.start(MonotonicClock())
    after = time.time_ns()
    now = tb.ros_ns(time.monotonic())
    assert tb.clock == "monotonic" and before <= now and now - after < 5 * 10**9  # it maps to about now
    sim = TimeBase.start(ManualClock(12.5))
    assert sim.clock == "simulated" and before <= sim.ros_ns(12.5) <= time.time_ns()
