"""The rclpy link: only where rclpy imports (it cannot be installed in CI)."""

from __future__ import annotations

import importlib.util

import pytest

from interfaces.errors import OptionalDependencyError
from interfaces.stretch import LINKS, Ros2Link
from interfaces.stretch.safety import SafetyLimits

HAS_RCLPY = importlib.util.find_spec("rclpy") is not None


def test_registry_has_the_fixed_names() -> None:
    assert sorted(LINKS) == ["dds", "ros2", "sim"]
    assert LINKS["ros2"] is Ros2Link


@pytest.mark.skipif(HAS_RCLPY, reason="rclpy is installed here")
def test_without_rclpy_the_error_says_what_is_missing() -> None:
    with pytest.raises(OptionalDependencyError, match="the ros2 link needs rclpy"):
        Ros2Link(SafetyLimits(0.1, 0.5))


@pytest.mark.skipif(not HAS_RCLPY, reason="rclpy is not installed (needs a sourced ROS 2 Humble or Jazzy)")
def test_ros2_link_round_trip_with_fake_stretch(fake_stretch, dds_domain, monkeypatch) -> None:  # noqa: ANN001
    # Under rmw_cyclonedds_cpp the rclpy node meets fake-stretch over the same DDS wire format.
    monkeypatch.setenv("ROS_DOMAIN_ID", str(dds_domain))
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")
    fake_stretch()
    with Ros2Link(SafetyLimits(0.2, 0.5)) as link:
        assert link.navigation_mode is True
        assert link.latest_odometry() is not None
