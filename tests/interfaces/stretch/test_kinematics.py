"""The base model against hand-computed arcs, ramps and the driver's timeout."""

from __future__ import annotations

import math

import pytest

from interfaces.stretch.kinematics import BaseParams, DiffDriveBase, compose, integrate_arc, relative, wrap_angle
from interfaces.types import Pose2D, Velocity

# Acceleration limits so high that speeds jump: the arcs are then exact circles.
INSTANT = BaseParams(max_linear_accel=1e9, max_angular_accel=1e9, command_timeout_s=1e9)


def drive(params: BaseParams, v: Velocity, seconds: float) -> DiffDriveBase:
    base = DiffDriveBase(params)
    base.command(v, 0.0)
    base.advance_to(seconds)
    return base


def test_integrate_arc_quarter_circle() -> None:
    # 0.5 m radius, a quarter turn left from the origin heading +x ends at (0.5, 0.5) heading +y.
    p = integrate_arc(Pose2D(0, 0, 0), 0.5 * math.pi / 2, math.pi / 2, 1.0)
    assert (p.x, p.y, p.yaw) == (pytest.approx(0.5), pytest.approx(0.5), pytest.approx(math.pi / 2))


def test_integrate_arc_straight() -> None:
    p = integrate_arc(Pose2D(1, 1, math.pi / 2), 0.2, 0.0, 2.0)
    assert (p.x, p.y, p.yaw) == (pytest.approx(1.0), pytest.approx(1.4), pytest.approx(math.pi / 2))


@pytest.mark.parametrize(("v", "w", "t"), [(0.2, 0.5, 3.0), (0.1, -0.3, 4.0), (0.3, 1.0, 2.0)])
def test_constant_command_follows_the_hand_computed_arc(v: float, w: float, t: float) -> None:
    base = drive(INSTANT, Velocity(v, w), t)
    r = v / w
    # x = r sin(wt), y = r (1 - cos(wt)), yaw = wt  (start at the origin, heading +x)
    assert base.pose.x == pytest.approx(r * math.sin(w * t), abs=1e-9)
    assert base.pose.y == pytest.approx(r * (1 - math.cos(w * t)), abs=1e-9)
    assert base.pose.yaw == pytest.approx(wrap_angle(w * t), abs=1e-9)


def test_in_place_turn() -> None:
    base = drive(INSTANT, Velocity(0.0, 0.5), 2.0)
    assert (base.pose.x, base.pose.y, base.pose.yaw) == (0.0, 0.0, pytest.approx(1.0))


def test_acceleration_ramp_by_hand() -> None:
    # 1 m/s^2 to 0.3 m/s: 0.3 s ramp covering 0.3^2 / 2 = 0.045 m, then 0.3 m/s for 1.7 s.
    params = BaseParams(command_timeout_s=1e9, max_linear_accel=1.0)
    base = drive(params, Velocity(0.3, 0.0), 2.0)
    assert base.pose.x == pytest.approx(0.045 + 0.3 * 1.7, abs=1e-9)
    assert base.velocity.linear == pytest.approx(0.3)


def test_speeds_are_clipped_to_the_base_limits() -> None:
    base = drive(INSTANT, Velocity(5.0, -5.0), 1.0)
    assert base.velocity == Velocity(0.3, -1.0)


def test_driver_timeout_stops_the_base() -> None:
    params = BaseParams(max_linear_accel=1e9, max_angular_accel=1e9)  # 0.5 s timeout
    base = drive(params, Velocity(0.2, 0.0), 2.0)
    # Moves only while the Twist is fresh: 0.5 s at 0.2 m/s.
    assert base.pose.x == pytest.approx(0.1, abs=params.step_s * 0.2 + 1e-9)
    assert base.velocity == Velocity.ZERO


def test_non_finite_twist_stops_the_base() -> None:
    base = DiffDriveBase(INSTANT)
    base.command(Velocity(0.2, 0.0), 0.0)
    base.advance_to(0.5)
    base.command(Velocity(math.nan, 0.0), 0.5)
    base.advance_to(1.0)
    assert base.velocity == Velocity.ZERO


def test_fixed_steps_do_not_drift_in_time() -> None:
    base = DiffDriveBase(BaseParams())
    base.advance_to(180.0)
    assert base.t == pytest.approx(180.0, abs=1e-9)


def test_noise_is_deterministic_under_a_seed() -> None:
    params = BaseParams(velocity_noise=0.05, command_timeout_s=1e9)

    def run(seed: int) -> Pose2D:
        base = DiffDriveBase(params, seed=seed)
        base.command(Velocity(0.2, 0.3), 0.0)
        base.advance_to(5.0)
        return base.pose

    assert run(1) == run(1)
    assert run(1) != run(2)


def test_compose_and_relative_are_inverse() -> None:
    a, b = Pose2D(1.0, 2.0, 0.7), Pose2D(-0.3, 0.4, -2.0)
    c = compose(a, b)
    back = relative(a, c)
    assert back == (pytest.approx(b.x), pytest.approx(b.y), pytest.approx(b.yaw))


def test_params_from_the_protocol_and_bad_values() -> None:
    params = BaseParams.from_mapping({"robot": {"footprint": [0.4, 0.3], "max_linear": 0.2}})
    assert params.footprint == (0.4, 0.3) and params.max_linear == 0.2
    with pytest.raises(
        ValueError, match=r"unknown key 'max_linear_acel' in the \[robot\] table \(did you mean 'max_linear_accel'\?\)"
    ):
        BaseParams.from_mapping({"robot": {"max_linear_acel": 1}})
    with pytest.raises(ValueError, match=r"\[robot\] max_linear = '0.3': expected a number"):
        BaseParams.from_mapping({"robot": {"max_linear": "0.3"}})
    with pytest.raises(ValueError, match=r"\[robot\] max_angular = -1.0"):
        BaseParams.from_mapping({"robot": {"max_angular": -1}})
    with pytest.raises(ValueError, match=r"needs a \[robot\] table"):
        BaseParams.from_mapping({})
