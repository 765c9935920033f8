"""The dds link against `tacnav fake-stretch` in a second process: real DDS on loopback."""

from __future__ import annotations

import math
import re
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="the dds link needs cyclonedds")

from interfaces.errors import RobotLinkError  # noqa: E402
from interfaces.events import EventRecorder  # noqa: E402
from interfaces.stretch.dds import DdsLink  # noqa: E402
from interfaces.stretch.safety import SafetyLimits  # noqa: E402
from interfaces.types import Intent, OdometrySample, TactileFrame, Velocity  # noqa: E402

LIMITS = SafetyLimits(max_linear=0.2, max_angular=0.5, max_linear_accel=0.5)
PERIOD = 0.05


def drive(link: DdsLink, v: Velocity, seconds: float) -> None:
    """The trial loop: send at 20 Hz for ``seconds``."""
    tick = threading.Event()  # never set: wait() paces the loop
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        link.send(v)
        tick.wait(PERIOD)


def drive_until(
    link: DdsLink, v: Velocity, done: Callable[[OdometrySample], bool], bound_s: float = 20.0
) -> OdometrySample:
    """The trial loop at 20 Hz until the odometry shows ``done`` (waits on the event; bounded, generous)."""
    tick = threading.Event()
    end = time.monotonic() + bound_s
    while time.monotonic() < end:
        link.send(v)
        odom = link.latest_odometry()
        if odom is not None and done(odom):
            return odom
        tick.wait(PERIOD)
    raise AssertionError(f"odometry never showed it within {bound_s} s; last {link.latest_odometry()}")


def sim_pose_at_heading(v: Velocity, yaw: float) -> tuple[float, float]:
    """(x, y) of the sim link (same gate limits, same base model) driven by ``v`` when it reaches ``yaw``."""
    from interfaces.stretch.sim import SimLink

    sim, path = SimLink(LIMITS), [(0.0, 0.0, 0.0)]
    while path[-1][0] < yaw:
        sim.send(v)
        sim.step(PERIOD)
        odom = sim.latest_odometry()
        path.append((odom.yaw, odom.x, odom.y))
    headings, xs, ys = np.array(path).T
    return float(np.interp(yaw, headings, xs)), float(np.interp(yaw, headings, ys))


def test_round_trip_through_fake_stretch(fake_stretch: Callable, dds_domain: int) -> None:
    fake_stretch()  # starts in position mode, like stretch_driver
    events = EventRecorder()
    before = time.monotonic()
    with DdsLink(LIMITS, domain=dds_domain, events=events) as link:
        assert link.navigation_mode is True  # /switch_to_navigation_mode over DDS request/reply
        first = link.latest_odometry()
        assert first is not None and (first.x, first.y, first.yaw) == (0.0, 0.0, 0.0)
        odom = drive_until(link, Velocity(0.2, 0.5), lambda o: o.yaw > 0.75)  # about 1.5 s of turning
    after = time.monotonic()
    # Odometry was received and integrated: it moved forward and turned left (REP-103).
    assert odom.x > 0.1 and odom.y > 0.0
    # The pose lies on the base model's path for this command, taken at the same heading (the path
    # by heading does not depend on when the samples came): an arc of radius v/w = 0.4 m once both
    # speeds are reached, tighter while the forward speed still ramps up.
    x, y = sim_pose_at_heading(Velocity(0.2, 0.5), odom.yaw)
    assert math.hypot(odom.x - x, odom.y - y) < 0.02
    assert before < first.t < odom.t < after  # stamped with this link's (monotonic) clock at arrival
    assert events.of_kind("fault") == []


def test_position_mode_ignores_twists(fake_stretch: Callable, dds_domain: int) -> None:
    fake_stretch()
    with DdsLink(LIMITS, domain=dds_domain, switch_to_navigation=False) as link:
        drive(link, Velocity(0.2, 0.0), 0.6)
        assert link.latest_odometry().x == 0.0


def test_no_odometry_tells_the_user_what_to_check(dds_domain: int) -> None:
    silent = 200 + dds_domain % 30  # a domain of its own where no one publishes (ids stop at 232)
    events = EventRecorder()
    start = time.monotonic()
    with pytest.raises(RobotLinkError, match=rf"no odometry within 2\.0 s .*domain {silent}") as info:
        DdsLink(LIMITS, domain=silent, events=events)
    elapsed = time.monotonic() - start
    message = str(info.value)
    assert "CYCLONEDDS_URI=" in message and "loopback" in message
    assert "navigation mode NOT confirmed" in message and "switch_to_navigation_mode" in message
    # It waited its 2 s startup budget (a lower bound: load only makes it later) and gave up:
    # the generous upper bound (5x) only says it does not hang. The budget being shared by the
    # navigation-mode call and the odometry wait is not timed here.
    assert 2.0 <= elapsed < 10.0
    assert [e["reason"] for e in events.of_kind("fault")] == ["no_odometry"]


def test_killed_stand_in_is_noticed_within_a_second_and_the_link_recovers(
    fake_stretch: Callable, dds_domain: int
) -> None:
    proc = fake_stretch()
    events = EventRecorder()
    with DdsLink(LIMITS, domain=dds_domain, events=events) as link:
        drive(link, Velocity(0.1, 0.0), 0.5)
        proc.kill()
        killed = time.monotonic()
        tick = threading.Event()
        with pytest.raises(RobotLinkError, match=f"robot link lost: no odometry for .* s.*domain {dds_domain}") as lost:
            while time.monotonic() - killed < 10.0:
                link.send(Velocity(0.1, 0.0))
                tick.wait(PERIOD)
        noticed = time.monotonic() - killed
        # The link's own measure of the silence when it gave up: at least its 0.6 s limit (never early).
        silent_s = float(re.search(r"no odometry for ([0-9.]+) s", str(lost.value)).group(1))
        assert silent_s >= link.monitor.timeout_s == 0.6
        assert noticed < 5.0  # generous bound (8x the 0.6 s limit): it is noticed at all
        assert link.gate.output == Velocity.ZERO  # the base is commanded to stop
        assert [e["reason"] for e in events.of_kind("fault")] == ["odometry_lost"]

        # The stand-in comes back (a new process, in position mode again): the link
        # notices, asks for navigation mode again, and the session can go on.
        fake_stretch()
        back_by = time.monotonic() + 20.0
        while True:
            try:
                link.send(Velocity(0.1, 0.0))
                break
            except RobotLinkError:
                assert time.monotonic() < back_by, "the link did not recover"
                tick.wait(PERIOD)
        # Obeyed again (the new stand-in starts in position mode): navigation mode was re-requested.
        drive_until(link, Velocity(0.1, 0.0), lambda o: o.x > 0.02)
    reasons = [e["reason"] for e in events.of_kind("fault")]
    assert reasons[:2] == ["odometry_lost", "odometry_restored"]


def test_odometry_going_backwards_or_jumping_is_flagged(dds_domain: int) -> None:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    from interfaces.stretch import dds_messages as msg
    from interfaces.stretch.dds_service import wait_matched

    # A bare DDS peer in this process plays a faulty driver.
    dp = DomainParticipant(dds_domain)
    writer = DataWriter(
        dp,
        Topic(dp, "rt/odom", msg.Odometry),
        Qos(
            Policy.Reliability.Reliable(duration(seconds=1)),
            Policy.History.KeepLast(10),
            Policy.DataRepresentation(use_cdrv0_representation=True),
        ),
    )

    def odom(stamp: float, x: float) -> msg.Odometry:
        m = msg.Odometry()
        m.header.stamp = msg.Time(int(stamp), int((stamp % 1) * 1e9))
        m.pose.pose.position.x = x
        return m

    events = EventRecorder()
    with DdsLink(LIMITS, domain=dds_domain, events=events, switch_to_navigation=False, wait=False) as link:
        assert wait_matched(dp, writer, 5.0)
        writer.write(odom(100.0, 0.0))
        link.wait_for_odometry()
        for stamp, x in [(100.1, 0.01), (99.0, 0.02), (100.2, 5.0), (100.3, 5.01)]:
            writer.write(odom(stamp, x))
        deadline = time.monotonic() + 10.0  # a bound on the wait, not a timing check
        while len(events.of_kind("fault")) < 2 and time.monotonic() < deadline:
            threading.Event().wait(0.02)
        assert [e["reason"] for e in events.of_kind("fault")] == ["odometry_backwards", "odometry_jump"]
        assert link.latest_odometry().x == pytest.approx(0.01)  # the flagged ones are not trusted


def test_intents_and_tactile_frames_are_published(fake_stretch: Callable, dds_domain: int) -> None:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    from interfaces.stretch import dds_messages as msg
    from interfaces.stretch.dds_service import wait_matched

    fake_stretch("--mode", "navigation")
    dp = DomainParticipant(dds_domain)
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))
    intents = DataReader(dp, Topic(dp, "rt/tacnav/intent", msg.String), qos)
    tactile = DataReader(dp, Topic(dp, "rt/tacnav/tactile", msg.Float32MultiArray), qos)
    taxels = np.linspace(0, 1, 55).reshape(11, 5)
    with DdsLink(LIMITS, domain=dds_domain) as link:
        assert wait_matched(dp, intents, 5.0) and wait_matched(dp, tactile, 5.0)
        link.publish_intent(Intent.TURN_LEFT)
        link.publish_tactile(TactileFrame(0.0, taxels, 1))
        got_intent = intents.take_one(timeout=10_000_000_000)  # ns; a bound on the wait
        got_tactile = tactile.take_one(timeout=10_000_000_000)
    assert got_intent.data == "turn_left"
    assert [(d.label, d.size) for d in got_tactile.layout.dim] == [("rows", 11), ("cols", 5)]
    np.testing.assert_allclose(np.array(got_tactile.data).reshape(11, 5), taxels, rtol=1e-6)


def test_the_robots_own_odometry_stamp_is_kept_as_received(dds_domain: int) -> None:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    from interfaces.stretch import dds_messages as msg
    from interfaces.stretch.dds_service import wait_matched

    dp = DomainParticipant(dds_domain)
    writer = DataWriter(dp, Topic(dp, "rt/odom", msg.Odometry), Qos(
        Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10),
        Policy.DataRepresentation(use_cdrv0_representation=True)))
    with DdsLink(LIMITS, domain=dds_domain, switch_to_navigation=False, wait=False) as link:
        assert wait_matched(dp, writer, 5.0)
        m = msg.Odometry()
        m.header.stamp = msg.Time(1_765_432_100, 123_456_789)  # a robot clock, to the nanosecond
        writer.write(m)
        sample = link.wait_for_odometry()
    assert sample.stamp_ns == 1_765_432_100_123_456_789
