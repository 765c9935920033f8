"""Odometry health: startup, loss and recovery, backwards and jumping odometry."""

from __future__ import annotations

import pytest

from interfaces.clock import ManualClock
from interfaces.errors import RobotLinkError
from interfaces.events import EventRecorder
from interfaces.stretch.health import OdometryMonitor


def make() -> tuple[OdometryMonitor, ManualClock, EventRecorder, list[int]]:
    clock, events, restored = ManualClock(), EventRecorder(), []
    monitor = OdometryMonitor(
        clock=clock,
        events=events,
        timeout_s=0.6,
        startup_s=2.0,
        max_linear=0.3,
        max_angular=1.0,
        hint=lambda: "is fake-stretch running on domain 7?",
        on_restore=lambda: restored.append(1),
    )
    monitor.start()
    return monitor, clock, events, restored


def feed(monitor: OdometryMonitor, clock: ManualClock, n: int, x0: float = 0.0, stamp0: float = 1000.0) -> None:
    """n samples at 30 Hz moving at 0.1 m/s along x."""
    for k in range(n):
        clock.advance(1 / 30)
        monitor.accept(stamp0 + k / 30, x0 + 0.1 * k / 30, 0.0, 0.0, 0.1, 0.0)


def test_no_odometry_at_start_names_what_to_check() -> None:
    monitor, clock, events, _ = make()
    clock.advance(1.9)
    monitor.check()  # still within the startup time
    clock.advance(0.2)
    for _ in range(2):
        with pytest.raises(RobotLinkError, match=r"no odometry within 2.0 s .*fake-stretch running on domain 7"):
            monitor.check()
    assert [e["reason"] for e in events.of_kind("fault")] == ["no_odometry"]  # reported once


def test_loss_and_recovery() -> None:
    monitor, clock, events, restored = make()
    feed(monitor, clock, 30)
    monitor.check()
    clock.advance(0.5)
    monitor.check()
    clock.advance(0.2)
    with pytest.raises(RobotLinkError, match=r"robot link lost: no odometry for 0.7\d s"):
        monitor.check()
    with pytest.raises(RobotLinkError, match=r"robot link lost: no odometry for 0.7\d s"):  # still lost
        monitor.check()
    assert [e["reason"] for e in events.of_kind("fault")] == ["odometry_lost"]
    feed(monitor, clock, 3, x0=0.1, stamp0=1002.0)
    monitor.check()
    assert [e["reason"] for e in events.of_kind("fault")] == ["odometry_lost", "odometry_restored"]
    assert restored == [1]


def test_backwards_stamps_are_flagged_and_not_trusted() -> None:
    monitor, clock, events, _ = make()
    feed(monitor, clock, 10)
    good = monitor.latest
    clock.advance(1 / 30)
    assert not monitor.accept(999.0, 0.04, 0.0, 0.0, 0.1, 0.0)
    assert monitor.latest == good
    assert events.of_kind("fault")[0]["reason"] == "odometry_backwards"


def test_a_jump_is_flagged_and_trust_returns_after_consistent_samples() -> None:
    monitor, clock, events, _ = make()
    feed(monitor, clock, 10)
    good = monitor.latest
    clock.advance(1 / 30)
    assert not monitor.accept(1000.4, 2.0, 0.0, 0.0, 0.1, 0.0)  # 2 m in 33 ms
    assert events.of_kind("fault")[0]["reason"] == "odometry_jump"
    # The next three consistent samples settle it; the fourth is trusted.
    results = []
    for k in range(1, 5):
        clock.advance(1 / 30)
        results.append(monitor.accept(1000.4 + k / 30, 2.0 + 0.1 * k / 30, 0.0, 0.0, 0.1, 0.0))
    assert results == [False, False, False, True]
    assert monitor.latest != good and monitor.latest.x == pytest.approx(2.0 + 0.4 / 30)
    assert monitor.flagged == 1


def test_non_finite_odometry_is_flagged() -> None:
    monitor, clock, events, _ = make()
    assert not monitor.accept(1000.0, float("nan"), 0.0, 0.0, 0.0, 0.0)
    assert events.of_kind("fault")[0]["reason"] == "odometry_invalid"
    assert monitor.latest is None
