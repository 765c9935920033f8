"""A differential-drive model of the Stretch 3 base, as stretch_driver drives it.

One model serves the ``sim`` link and ``tacnav fake-stretch``, so the simulated
study and the DDS stand-in move alike. What it models:

- the driver's command handling in navigation mode: the last Twist is the
  target until ``command_timeout_s`` passes without a new one, then zero;
- the base's limits: speeds clipped to ``max_linear`` / ``max_angular``, the
  speed approaching the target no faster than ``max_linear_accel`` /
  ``max_angular_accel``;
- odometry: arc integration over a fixed step of the mean speed in the step
  (exact for constant arcs and straight ramps), with optional multiplicative speed noise from a seeded generator
  (wheel slip), so runs are deterministic under a seed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from interfaces.config_table import check_table_keys
from interfaces.types import OdometrySample, Pose2D, Velocity

__all__ = [
    "STRETCH3_LIMITS",
    "BaseLimits",
    "BaseParams",
    "DiffDriveBase",
    "compose",
    "integrate_arc",
    "relative",
    "wrap_angle",
]

_ORIGIN = Pose2D(0.0, 0.0, 0.0)


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to [-pi, pi), rad."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def integrate_arc(pose: Pose2D, linear: float, angular: float, dt: float) -> Pose2D:
    """The pose after moving at constant speeds for ``dt`` s (exact circular arc).

    Parameters
    ----------
    pose : Pose2D
        Start pose (m, m, rad).
    linear, angular : float
        Forward speed (m/s) and yaw rate (rad/s), REP-103 signs.
    dt : float
        Duration, s.
    """
    x, y, yaw = pose
    dyaw = angular * dt
    if abs(dyaw) < 1e-9:
        # Straight line (second-order term keeps tiny turns accurate).
        mid = yaw + dyaw / 2
        return Pose2D(x + linear * dt * math.cos(mid), y + linear * dt * math.sin(mid), wrap_angle(yaw + dyaw))
    r = linear / angular
    return Pose2D(
        x + r * (math.sin(yaw + dyaw) - math.sin(yaw)),
        y - r * (math.cos(yaw + dyaw) - math.cos(yaw)),
        wrap_angle(yaw + dyaw),
    )


def _ramp(v0: float, target: float, accel: float, dt: float) -> tuple[float, float]:
    """Speed at the end of a step and mean speed over it, approaching ``target``
    at ``accel`` (units/s^2) from ``v0`` and holding it once reached."""
    dv = target - v0
    tau = min(abs(dv) / accel, dt)  # time spent accelerating
    v1 = v0 + math.copysign(accel * tau, dv)
    mean = (v0 * tau + 0.5 * math.copysign(accel, dv) * tau * tau + v1 * (dt - tau)) / dt
    return (target if tau < dt else v1), mean


@dataclass(frozen=True, slots=True)
class BaseLimits:
    """What a differential-drive base itself can do (no protocol may ask for more).

    Attributes
    ----------
    wheel_speed : float
        Highest speed of either wheel over the floor, m/s.
    wheel_accel : float
        Highest acceleration of either wheel, m/s^2.
    wheel_separation : float
        Distance between the wheels, m.
    source : str
        Where the figures come from.
    """

    wheel_speed: float
    wheel_accel: float
    wheel_separation: float
    source: str

    @property
    def max_linear(self) -> float:
        """Top forward speed (both wheels at ``wheel_speed``), m/s."""
        return self.wheel_speed

    @property
    def max_linear_accel(self) -> float:
        """Top forward acceleration, m/s^2."""
        return self.wheel_accel

    @property
    def max_angular(self) -> float:
        """Top yaw rate, turning in place (wheels at +-``wheel_speed``), rad/s."""
        return 2.0 * self.wheel_speed / self.wheel_separation

    @property
    def max_angular_accel(self) -> float:
        """Top yaw acceleration, turning in place, rad/s^2."""
        return 2.0 * self.wheel_accel / self.wheel_separation

    def wheel_speed_of(self, linear: float, angular: float) -> float:
        """Speed of the faster wheel for a Twist (m/s, rad/s), m/s.

        Above :attr:`wheel_speed` the driver clips that wheel alone, so the
        robot follows another arc than the one commanded.
        """
        return abs(linear) + abs(angular) * self.wheel_separation / 2.0


STRETCH3_LIMITS = BaseLimits(
    wheel_speed=0.3,
    wheel_accel=0.3,
    wheel_separation=0.3153,
    source=(
        "hello-robot/stretch_body body/stretch_body/robot_params_SE3.py: base motion 'max' vel_m 0.3, "
        "accel_m 0.3, wheel_separation_m 0.3153; base.py set_velocity clips each wheel to max vel_m"
    ),
)
"""The Stretch 3 base's own limits (``docs/robot-links.md`` cites them)."""


@dataclass(frozen=True, slots=True)
class BaseParams:
    """Limits and rates of the base and its driver (the protocol's ``[robot]``).

    Attributes
    ----------
    footprint : tuple of float
        ``(length, width)`` of the base, m.
    max_linear, max_angular : float
        Speed limits of the base, m/s and rad/s.
    max_linear_accel, max_angular_accel : float
        Acceleration limits, m/s^2 and rad/s^2.
    command_timeout_s : float
        The driver stops the base when no Twist arrived for this long, s.
    odometry_rate_hz : float
        Odometry publishing rate, Hz.
    step_s : float
        Fixed integration step, s.
    velocity_noise : float
        Standard deviation of the multiplicative speed noise per step (0: none).
    """

    footprint: tuple[float, float] = (0.34, 0.33)
    max_linear: float = 0.3
    max_angular: float = 1.0
    max_linear_accel: float = 0.3
    max_angular_accel: float = 1.9
    command_timeout_s: float = 0.5
    odometry_rate_hz: float = 30.0
    step_s: float = 1.0 / 60.0
    velocity_noise: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "max_linear",
            "max_angular",
            "max_linear_accel",
            "max_angular_accel",
            "command_timeout_s",
            "odometry_rate_hz",
            "step_s",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"[robot] {name} = {value!r}: expected a finite number > 0")
        if not (math.isfinite(self.velocity_noise) and self.velocity_noise >= 0):
            raise ValueError(f"[robot] velocity_noise = {self.velocity_noise!r}: expected a number >= 0")

    @classmethod
    def from_mapping(cls, protocol: Mapping[str, Any]) -> BaseParams:
        """Parameters from a parsed protocol's ``[robot]`` table (missing keys: defaults).

        Raises
        ------
        ValueError
            For an unknown key (naming the nearest valid one) or a bad value.
        """
        robot = protocol.get("robot")
        if not isinstance(robot, Mapping):
            raise ValueError(f"the protocol needs a [robot] table, got {robot!r}")
        check_table_keys(robot, cls, "[robot] table")
        values: dict[str, Any] = {}
        for key, value in robot.items():
            if key == "footprint":
                ok = isinstance(value, list | tuple) and len(value) == 2 and all(_positive(v) for v in value)
                if not ok:
                    raise ValueError(f"[robot] footprint = {value!r}: expected [length, width], two numbers > 0 (m)")
                values[key] = (float(value[0]), float(value[1]))
            elif isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"[robot] {key} = {value!r}: expected a number")
            else:
                values[key] = float(value)
        return cls(**values)


def _positive(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0


class DiffDriveBase:
    """The base under stretch_driver: Twist in, motion and odometry out.

    Time is explicit: :meth:`command` stamps a Twist with the caller's time and
    :meth:`advance_to` integrates in fixed steps up to a time. Nothing here
    reads a clock or starts a thread.

    Parameters
    ----------
    params : BaseParams
        Limits, rates and step.
    pose : Pose2D, optional
        Start pose (default: origin).
    t0 : float, optional
        Start time, s.
    seed : int or None, optional
        Seed of the speed noise generator (only used when
        ``params.velocity_noise > 0``).
    """

    def __init__(self, params: BaseParams, pose: Pose2D = _ORIGIN, t0: float = 0.0, seed: int | None = None) -> None:
        self.params = params
        self.pose = Pose2D(*pose)
        self.velocity = Velocity.ZERO  # actual speed, after the acceleration limits
        self._t0 = float(t0)
        self._steps = 0
        self._cmd = Velocity.ZERO
        self._cmd_t = -math.inf
        self._rng = np.random.default_rng(seed)

    @property
    def t(self) -> float:
        """Time the model has been integrated to, s."""
        return self._t0 + self._steps * self.params.step_s

    def command(self, velocity: Velocity, t: float) -> None:
        """A Twist arrives at time ``t`` (s): the driver's new target, clipped to the limits.

        Non-finite values stop the base, as the firmware would refuse them.
        """
        p = self.params
        if not velocity.is_finite():
            velocity = Velocity.ZERO
        self._cmd = Velocity(
            min(max(velocity.linear, -p.max_linear), p.max_linear),
            min(max(velocity.angular, -p.max_angular), p.max_angular),
        )
        self._cmd_t = t

    def target(self, t: float) -> Velocity:
        """The driver's target at ``t``: the last Twist, or zero after the timeout."""
        return self._cmd if t - self._cmd_t < self.params.command_timeout_s else Velocity.ZERO

    def step(self) -> Pose2D:
        """Integrate one fixed step and return the new pose."""
        p = self.params
        target = self.target(self.t)
        old = self.velocity
        linear_end, linear = _ramp(old.linear, target.linear, p.max_linear_accel, p.step_s)
        angular_end, angular = _ramp(old.angular, target.angular, p.max_angular_accel, p.step_s)
        if p.velocity_noise > 0 and (linear or angular):
            slip = self._rng.normal(1.0, p.velocity_noise, size=2)
            linear, angular = linear * slip[0], angular * slip[1]
        self.velocity = Velocity(linear_end, angular_end)
        self.pose = integrate_arc(self.pose, linear, angular, p.step_s)
        self._steps += 1
        return self.pose

    def advance_to(self, t: float) -> int:
        """Integrate whole steps while they end at or before ``t`` (s); return how many."""
        n = 0
        while self.t + self.params.step_s <= t + 1e-9:
            self.step()
            n += 1
        return n

    def halt(self) -> None:
        """Stop dead (a collision): speed zero, target cleared."""
        self.velocity = Velocity.ZERO
        self._cmd = Velocity.ZERO

    def odometry(self) -> OdometrySample:
        """The current odometry reading (time, pose, actual speed)."""
        x, y, yaw = self.pose
        return OdometrySample(self.t, x, y, yaw, self.velocity.linear, self.velocity.angular)


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """``a (+) b``: pose ``b`` (given in frame ``a``) expressed in ``a``'s parent frame."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    return Pose2D(a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, wrap_angle(a.yaw + b.yaw))


def relative(origin: Pose2D, pose: Pose2D) -> Pose2D:
    """``origin^-1 (+) pose``: ``pose`` expressed in the frame of ``origin``."""
    dx, dy = pose.x - origin.x, pose.y - origin.y
    c, s = math.cos(origin.yaw), math.sin(origin.yaw)
    return Pose2D(c * dx + s * dy, -s * dx + c * dy, wrap_angle(pose.yaw - origin.yaw))
