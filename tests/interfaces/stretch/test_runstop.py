"""The runstop over real DDS: `tacnav fake-stretch` serves /runstop (std_srvs/srv/SetBool) and publishes
/is_runstopped; the link's gate latches on a press and a release never restarts the base."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import pytest

pytest.importorskip("cyclonedds", reason="the dds link needs cyclonedds")

from interfaces.events import EventRecorder  # noqa: E402
from interfaces.stretch.dds import DdsLink  # noqa: E402
from interfaces.stretch.safety import SafetyLimits  # noqa: E402
from interfaces.types import RunstopLink, Velocity  # noqa: E402

LIMITS = SafetyLimits(max_linear=0.2, max_angular=0.5)


def until(predicate: Callable[[], bool], what: str, timeout: float = 10.0) -> None:
    """Wait (bounded) for ``predicate``, checking every 20 ms."""
    deadline = time.monotonic() + timeout
    tick = threading.Event()
    while not predicate():
        assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
        tick.wait(0.02)


def drive_until(link: DdsLink, v: Velocity, predicate: Callable[[], bool], what: str) -> None:
    deadline = time.monotonic() + 10.0
    tick = threading.Event()
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        link.send(v)
        tick.wait(0.05)


def test_fake_stretch_serves_runstop_and_the_gate_latches(fake_stretch: Callable, dds_domain: int) -> None:
    from cyclonedds.domain import DomainParticipant

    from interfaces.stretch.dds_service import SetBoolClient

    fake_stretch("--mode", "navigation")
    operator = SetBoolClient(DomainParticipant(dds_domain), "/runstop")  # someone else's /runstop call
    events = EventRecorder()
    with DdsLink(LIMITS, domain=dds_domain, events=events) as link:
        assert isinstance(link, RunstopLink)
        until(lambda: link.runstopped is False, "the first /is_runstopped")
        speed = lambda: link.latest_odometry().linear  # noqa: E731
        drive_until(link, Velocity(0.15, 0.0), lambda: speed() > 0.1, "the base to move")
        assert operator.call(5.0, data=True) == (True, "is_runstopped: True")
        until(lambda: link.runstopped is True, "/is_runstopped true")
        assert link.gate.estopped
        drive_until(link, Velocity(0.15, 0.0), lambda: speed() == 0.0, "the base to stop")  # commands are refused
        assert link.gate.output == Velocity.ZERO
        assert operator.call(5.0, data=False) == (True, "is_runstopped: False")
        until(lambda: link.runstopped is False, "/is_runstopped false")
        for _ in range(20):  # a second of commands after the release: still latched, the base stays still
            link.send(Velocity(0.15, 0.0))
            link.next_odometry(timeout=1.0)
        assert link.gate.estopped and speed() == 0.0
        link.clear_estop()  # only the experimenter's explicit release moves it again
        drive_until(link, Velocity(0.15, 0.0), lambda: speed() > 0.05, "the base to move after clear_estop")
    safety = [(e["reason"], e.get("detail")) for e in events.of_kind("safety")]
    assert ("estop", "runstop") in safety and safety.index(("estop", "runstop")) < [r for r, _ in safety].index(
        "runstop_released")


def test_request_runstop_presses_the_robots_runstop(fake_stretch: Callable, dds_domain: int) -> None:
    fake_stretch("--mode", "navigation")
    with DdsLink(LIMITS, domain=dds_domain) as link:
        assert link.request_runstop(True) == (True, "is_runstopped: True")
        until(lambda: link.runstopped is True, "/is_runstopped true")
        assert link.gate.estopped  # the robot's report latches the gate too


def test_request_runstop_without_a_server_fails_and_says_so(dds_domain: int) -> None:
    with DdsLink(LIMITS, domain=dds_domain, switch_to_navigation=False, wait=False) as link:
        success, message = link.request_runstop(True, timeout=0.5)
    assert not success and message == "no server for service '/runstop' found within 0.5 s"
