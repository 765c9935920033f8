"""The sim link and fake-stretch (same base model) agree on the same commands, sent at the same times."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import pytest

pytest.importorskip("cyclonedds", reason="the dds link needs cyclonedds")

from interfaces.clock import ManualClock  # noqa: E402
from interfaces.stretch.dds import DdsLink  # noqa: E402
from interfaces.stretch.kinematics import relative  # noqa: E402
from interfaces.stretch.safety import SafetyLimits  # noqa: E402
from interfaces.stretch.sim import SimLink  # noqa: E402
from interfaces.types import Velocity  # noqa: E402
from study.bench.robot_link import Pacer  # noqa: E402

LIMITS = SafetyLimits(max_linear=0.15, max_angular=0.5, max_linear_accel=0.5)
SEQUENCE = [(Velocity(0.15, 0.0), 1.5), (Velocity(0.15, 0.4), 1.5), (Velocity.ZERO, 0.5)]


def run(send: Callable[[Velocity], None], advance: Callable[[float], None]) -> None:
    for velocity, seconds in SEQUENCE:
        for _ in range(round(seconds / 0.05)):
            send(velocity)
            advance(0.05)


def test_sim_and_fake_stretch_end_within_a_few_centimetres(fake_stretch: Callable, dds_domain: int) -> None:
    fake_stretch("--mode", "navigation")
    sent: list[tuple[float, Velocity]] = []  # (monotonic time, command) of every send

    with DdsLink(LIMITS, domain=dds_domain, switch_to_navigation=False) as link:
        origin = link.wait_for_odometry().pose

        def send(v: Velocity) -> None:
            sent.append((time.monotonic(), v))
            link.send(v)

        run(send, Pacer())
        got = relative(origin, link.latest_odometry().pose)

    # The same commands into the sim link at the times they were really sent (the loop's own
    # stamps), so a late tick on a loaded machine moves both alike. What is left between the two
    # is DDS latency and the stand-in's 30 Hz loop phase: milliseconds.
    clock = ManualClock(sent[0][0])
    sim = SimLink(LIMITS, clock=clock)
    for t, v in sent:
        clock.advance(t - clock.now())
        sim.send(v)
    clock.advance(1.0)  # after the last zero: both bases come to rest
    expected = sim.latest_odometry().pose

    assert expected.x > 0.3  # it really drove
    assert math.hypot(got.x - expected.x, got.y - expected.y) < 0.03
    assert abs(math.remainder(got.yaw - expected.yaw, 2 * math.pi)) < 0.02
