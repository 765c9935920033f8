"""`tacnav fake-stretch` behaves like stretch_driver: 0.5 s Twist timeout; zero on link exit."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import pytest

pytest.importorskip("cyclonedds", reason="the dds link needs cyclonedds")

from interfaces.stretch.dds import DdsLink  # noqa: E402
from interfaces.stretch.kinematics import BaseParams  # noqa: E402
from interfaces.stretch.safety import SafetyLimits  # noqa: E402
from interfaces.types import Velocity  # noqa: E402


@pytest.fixture
def bare_peer(dds_domain: int):  # noqa: ANN201
    """A raw DDS participant with a Twist writer and an Odometry reader (no link, no gate)."""
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    from interfaces.stretch import dds_messages as msg

    dp = DomainParticipant(dds_domain)
    plain = Policy.DataRepresentation(use_cdrv0_representation=True)
    twist = DataWriter(dp, Topic(dp, "rt/stretch/cmd_vel", msg.Twist), Qos(Policy.Reliability.Reliable(duration(seconds=1)), plain))
    odom = DataReader(dp, Topic(dp, "rt/odom", msg.Odometry), Qos(Policy.History.KeepLast(100)))
    return dp, twist, odom, msg


def collect(odom, seconds: float) -> list[tuple[float, float]]:  # noqa: ANN001
    """(arrival time, linear speed) of every odometry sample for ``seconds``."""
    out: list[tuple[float, float]] = []
    end = time.monotonic() + seconds
    tick = threading.Event()
    while time.monotonic() < end:
        out += [(time.monotonic(), s.twist.twist.linear.x) for s in odom.take(N=100) if hasattr(s, "twist")]
        tick.wait(0.01)
    return out


def test_one_twist_moves_the_base_for_half_a_second(fake_stretch: Callable, bare_peer) -> None:  # noqa: ANN001
    from interfaces.stretch.dds_service import wait_matched

    dp, twist, odom, msg = bare_peer
    fake_stretch("--mode", "navigation")
    assert wait_matched(dp, twist, 10.0) and wait_matched(dp, odom, 10.0)
    odom.take(N=100)
    twist.write(msg.Twist(msg.Vector3(0.2, 0.0, 0.0), msg.Vector3()))
    sent = time.monotonic()
    samples = collect(odom, 1.2)
    moving = [t - sent for t, v in samples if v > 0]
    assert moving, "the base never moved"
    # Moving until the driver's 0.5 s timeout (plus one 30 Hz loop and the deceleration from 0.2 m/s).
    stopping = 0.2 / BaseParams().max_linear_accel
    assert 0.55 < max(moving) < 0.5 + 0.034 + stopping + 0.05
    assert samples[-1][1] == 0.0


def test_leaving_the_link_on_an_exception_stops_the_base_at_once(
    fake_stretch: Callable, bare_peer, dds_domain: int  # noqa: ANN001
) -> None:
    dp, twist, odom, msg = bare_peer
    fake_stretch("--mode", "navigation")
    tick = threading.Event()
    with pytest.raises(KeyError):
        with DdsLink(SafetyLimits(0.1, 0.5), domain=dds_domain, switch_to_navigation=False) as link:
            for _ in range(30):
                link.send(Velocity(0.1, 0.0))
                tick.wait(0.05)
            odom.take(N=100)
            raise KeyError("the caller failed")
    left = time.monotonic()
    samples = collect(odom, 0.6)
    stopped = [t - left for t, v in samples if v == 0.0]
    # Zero went out on exit: stopped after the 0.1 s deceleration, well before the 0.5 s timeout.
    assert stopped and stopped[0] < 0.3
