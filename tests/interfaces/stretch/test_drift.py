"""The sim link and fake-stretch (same base model) agree on the same command sequence."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

pytest.importorskip("cyclonedds", reason="the dds link needs cyclonedds")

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
    sim = SimLink(LIMITS)
    run(sim.send, sim.step)
    expected = sim.latest_odometry().pose

    fake_stretch("--mode", "navigation")
    with DdsLink(LIMITS, domain=dds_domain, switch_to_navigation=False) as link:
        origin = link.wait_for_odometry().pose
        run(link.send, Pacer())
        got = relative(origin, link.latest_odometry().pose)

    assert expected.x > 0.3  # it really drove
    # DDS latency, real-time pacing jitter and the 30 Hz loop only shift timing by milliseconds.
    assert math.hypot(got.x - expected.x, got.y - expected.y) < 0.03
    assert abs(math.remainder(got.yaw - expected.yaw, 2 * math.pi)) < 0.02
