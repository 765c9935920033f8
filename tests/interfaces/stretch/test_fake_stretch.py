"""`tacnav fake-stretch` behaves like stretch_driver: 0.5 s Twist timeout; zero on link exit.

Timing is read from the peers' own stamps (the stand-in's odometry header
stamps, DDS source timestamps of the Twists), not from when this process got
round to reading them, and motion is checked by the distance the base covered.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import pytest

pytest.importorskip("cyclonedds", reason="the dds link needs cyclonedds")

from interfaces.stretch.dds import DdsLink  # noqa: E402
from interfaces.stretch.kinematics import BaseParams  # noqa: E402
from interfaces.stretch.safety import SafetyLimits  # noqa: E402
from interfaces.types import Velocity  # noqa: E402

BOUND_S = 20.0  # a bound on every wait below, not a timing check


class Odom(NamedTuple):
    """One odometry sample of the stand-in: its header stamp (s, wall clock), x (m) and speed (m/s)."""

    stamp: float
    x: float
    linear: float


class Peer(NamedTuple):
    """A raw DDS participant: a Twist writer, a Twist reader and an Odometry reader (no link, no gate)."""

    dp: Any
    twist: Any
    twists: Any
    odom: Any
    msg: Any


@pytest.fixture
def bare_peer(dds_domain: int) -> Peer:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    from interfaces.stretch import dds_messages as msg

    dp = DomainParticipant(dds_domain)
    plain = Policy.DataRepresentation(use_cdrv0_representation=True)
    reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), plain)
    cmd_vel = Topic(dp, "rt/stretch/cmd_vel", msg.Twist)
    twist = DataWriter(dp, cmd_vel, reliable)
    twists = DataReader(dp, cmd_vel, Qos(Policy.History.KeepLast(1000), base=reliable))
    odom = DataReader(dp, Topic(dp, "rt/odom", msg.Odometry), Qos(Policy.History.KeepLast(100)))
    return Peer(dp, twist, twists, odom, msg)


def odometry(reader: Any) -> list[Odom]:
    """The odometry samples waiting in ``reader``."""
    return [
        Odom(s.header.stamp.sec + s.header.stamp.nanosec * 1e-9, s.pose.pose.position.x, s.twist.twist.linear.x)
        for s in reader.take(N=100)
        if hasattr(s, "twist")
    ]


def odometry_until_stopped(reader: Any, then: int = 5) -> list[Odom]:
    """Odometry until the base has moved and then reported zero speed ``then`` times (bounded wait)."""
    out: list[Odom] = []
    tick = threading.Event()
    end = time.monotonic() + BOUND_S
    while time.monotonic() < end:
        out += odometry(reader)
        moved = [i for i, o in enumerate(out) if o.linear > 0]
        if moved and sum(o.linear == 0.0 for o in out[moved[0]:]) >= then:
            return out
        tick.wait(0.01)
    raise AssertionError(f"the base did not move and stop within {BOUND_S} s: {out[-5:]}")


def covered(speed: float, accel: float, hold_s: float) -> float:
    """Distance (m) of a base asked for ``speed`` (m/s) for ``hold_s`` (s) from rest, then zero,
    ramping both ways at ``accel`` (m/s^2): ``speed * hold_s`` once it reaches the speed, else
    ``accel * hold_s^2`` (up to ``accel * hold_s`` and back down: two triangles)."""
    return speed * hold_s if hold_s >= speed / accel else accel * hold_s**2


def test_one_twist_moves_the_base_for_half_a_second(fake_stretch: Callable, bare_peer: Peer) -> None:
    from interfaces.stretch.dds_service import wait_matched

    peer = bare_peer
    fake_stretch("--mode", "navigation")
    assert wait_matched(peer.dp, peer.twist, 10.0) and wait_matched(peer.dp, peer.odom, 10.0)
    rest: list[Odom] = []
    tick, end = threading.Event(), time.monotonic() + BOUND_S
    while not rest and time.monotonic() < end:  # a sample at rest first
        rest = odometry(peer.odom)
        tick.wait(0.01)
    peer.twist.write(peer.msg.Twist(peer.msg.Vector3(0.2, 0.0, 0.0), peer.msg.Vector3()))
    samples = rest + odometry_until_stopped(peer.odom)
    first = next(i for i, o in enumerate(samples) if o.linear > 0)
    stopped = next(o for o in samples[first:] if o.linear == 0.0)
    assert first >= 1 and all(o.linear == 0.0 and o.x == 0.0 for o in samples[:first])
    assert all(o.linear == 0.0 and o.x == stopped.x for o in samples[samples.index(stopped):])  # stays put
    # The base model drives toward 0.2 m/s for the driver's timeout, then stops, both ways at its
    # acceleration limit. The stand-in applies a Twist from the step after its previous 30 Hz loop
    # on, which lengthens that by at most the loop's gap (from its stamps) plus a 1/60 s step, and
    # the timeout ends on a step (one more). Half the timeout would cover a quarter of the distance
    # at most; no timeout, no stop at all.
    params = BaseParams()
    gap = samples[first].stamp - samples[first - 1].stamp
    shortest = params.command_timeout_s
    longest = params.command_timeout_s + gap + 2 * params.step_s
    assert covered(0.2, params.max_linear_accel, shortest) - 0.001 <= stopped.x
    assert stopped.x <= covered(0.2, params.max_linear_accel, longest) + 0.001


def test_leaving_the_link_on_an_exception_stops_the_base_at_once(
    fake_stretch: Callable, bare_peer: Peer, dds_domain: int
) -> None:
    peer = bare_peer
    fake_stretch("--mode", "navigation")
    tick = threading.Event()
    with pytest.raises(KeyError, match="the caller failed"):
        with DdsLink(SafetyLimits(0.1, 0.5), domain=dds_domain, switch_to_navigation=False) as link:
            for _ in range(30):
                link.send(Velocity(0.1, 0.0))
                tick.wait(0.05)
            peer.twists.take(N=1000)  # the odometry reader keeps its last 100 samples (3 s)
            raised = time.time()
            raise KeyError("the caller failed")
    left = time.time()
    samples = odometry_until_stopped(peer.odom)
    sent = [
        (s.sample_info.source_timestamp * 1e-9, s.linear.x) for s in peer.twists.take(N=1000) if hasattr(s, "linear")
    ]
    # Zero went out on the way out of the with-block: the last word on the wire is zero.
    zeros = [t for t, v in sent if v == 0.0]
    assert zeros and sent[-1][1] == 0.0 and raised <= zeros[0] <= left
    # The base obeyed it at once: from the zero on (the stand-in's stamps; the pose then is the last
    # sample's, moved on at its speed) it rolled its deceleration from 0.1 m/s, plus 2 cm (a 30 Hz
    # loop is 3 mm). Waiting for the 0.5 s timeout instead would roll about 4.5 cm more.
    last = [o for o in samples if o.stamp <= zeros[0]][-1]
    at_zero = last.x + last.linear * (zeros[0] - last.stamp)
    stopped = next(o for o in samples if o.stamp > zeros[0] and o.linear == 0.0)
    assert stopped.x - at_zero < 0.1**2 / (2 * BaseParams().max_linear_accel) + 0.02
