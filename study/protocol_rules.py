"""Rules across a protocol's tables: what no single table can check on its own.

Applied by :func:`study.protocol.inspect_protocol` after each table was read,
in this order (each failure is one problem naming both tables):

1. each condition's speed limits within ``[robot]``'s (``max_linear``,
   ``max_angular``, and ``max_linear_accel`` / ``max_angular_accel`` where a
   condition has them), and its fastest Twist within the Stretch 3's wheel
   speed (above it the driver clips one wheel and the robot leaves its arc);
2. ``[safety].max_linear_accel`` within ``[robot].max_linear_accel``;
3. ``[robot]`` within the Stretch 3's own base limits
   (:data:`~interfaces.stretch.kinematics.STRETCH3_LIMITS`, cited in
   ``docs/robot-links.md``);
4. the gate's watchdog shorter than the driver's command timeout
   (``[robot].command_timeout_s``, stretch_driver's ``timeout``: 0.5 s), so
   the gate's zero reaches the base before the driver gives up on its own;
5. the republish period (``1 / [study].control_rate_hz``) shorter than the
   watchdog, so a live caller never trips it;
6. the odometry timeout longer than one odometry period;
7. the tactile model the calibration trains: one for every tactile condition
   (a participant has one calibration), and for ``model = "responsive"`` a
   CK-SVM calibration (``[calibration].method = "ck-svm"``) and a decoder
   window on the calibration's sample grid (``window_samples = window_s *
   [calibration].sample_rate_hz``: the model is trained on that grid).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from interfaces.stretch.kinematics import STRETCH3_LIMITS, BaseParams
from study.protocol_schema import Context

__all__ = ["check_across_tables"]

_LIMITED = (
    ("max_linear", "m/s"),
    ("max_angular", "rad/s"),
    ("max_linear_accel", "m/s^2"),
    ("max_angular_accel", "rad/s^2"),
)


def _conditions_within_robot(
    raw: Mapping[str, Any], configs: Mapping[str, Any], robot: BaseParams, ctx: Context
) -> None:
    limits = STRETCH3_LIMITS
    for name in configs:
        table = raw["conditions"][name]
        where = f"conditions.{name}"
        for attr, unit in _LIMITED:
            if attr in table and table[attr] > getattr(robot, attr):
                ctx.bad_value(where, attr, table[attr], f"at most [robot].{attr} = {getattr(robot, attr):g} {unit}")
        wheel = limits.wheel_speed_of(table["max_linear"], table["max_angular"])
        if wheel > limits.wheel_speed + 1e-9:
            ctx.problem(
                f"[{where}] max_linear + max_angular * wheel_separation / 2 = {wheel:.3f} m/s: expected at most "
                f"the Stretch 3's wheel speed limit {limits.wheel_speed:g} m/s (the driver would clip one wheel)"
            )


def _robot_within_stretch(robot: BaseParams, ctx: Context) -> None:
    limits = STRETCH3_LIMITS
    for attr, unit in _LIMITED:
        own = getattr(limits, attr)
        value = getattr(robot, attr)
        if value > own + 1e-9:
            ctx.bad_value("robot", attr, value, f"at most the Stretch 3's own {own:.3g} {unit} ({limits.source})")


def _timing(study: Any, safety: Any, robot: BaseParams | None, ctx: Context) -> None:
    if robot is not None and safety.watchdog_s >= robot.command_timeout_s:
        ctx.bad_value(
            "safety", "watchdog_s", safety.watchdog_s,
            f"less than the driver's command timeout [robot].command_timeout_s = {robot.command_timeout_s:g} s",
        )
    if study is not None and 1.0 / study.control_rate_hz >= safety.watchdog_s:
        ctx.bad_value(
            "safety", "watchdog_s", safety.watchdog_s,
            f"more than the republish period 1 / [study].control_rate_hz = {1.0 / study.control_rate_hz:g} s",
        )
    if robot is not None and safety.odometry_timeout_s <= 1.0 / robot.odometry_rate_hz:
        ctx.bad_value(
            "safety", "odometry_timeout_s", safety.odometry_timeout_s,
            f"more than one odometry period 1 / [robot].odometry_rate_hz = {1.0 / robot.odometry_rate_hz:.3g} s",
        )


def _tactile_model(specs: Mapping[str, Any], configs: Mapping[str, Any], ctx: Context) -> None:
    from interfaces.tactile.config import TactileConfig

    tactile = {name: c for name, c in configs.items() if isinstance(c, TactileConfig)}
    models = {c.model for c in tactile.values()}
    if len(models) > 1:
        ctx.problem(
            f"tactile conditions {sorted(tactile)} use different models {sorted(models)}: expected one "
            "(a participant's calibration trains one tactile model)"
        )
    calibration = specs.get("calibration")
    if calibration is None:
        return
    for name, config in tactile.items():
        if config.model != "responsive":
            continue
        if calibration.method != "ck-svm":
            ctx.bad_value(
                "calibration", "method", calibration.method,
                f"'ck-svm' ([conditions.{name}].model = 'responsive' is built on the CK-SVM)",
            )
        grid = config.window_s * calibration.sample_rate_hz
        if abs(grid - config.window_samples) > 1e-6:
            ctx.bad_value(
                f"conditions.{name}", "window_samples", config.window_samples,
                f"window_s * [calibration].sample_rate_hz = {grid:g} (model = 'responsive' is trained "
                "on the calibration's sample grid)",
            )


def check_across_tables(
    raw: Mapping[str, Any],
    specs: Mapping[str, Any],
    robot: BaseParams | None,
    configs: Mapping[str, Any] | None,
    ctx: Context,
) -> None:
    """Apply the rules of this module; each table that failed on its own is skipped.

    Parameters
    ----------
    raw : mapping
        The parsed TOML.
    specs : mapping
        Table name -> the study layer's dataclass, or None where it failed.
    robot : BaseParams or None
    configs : mapping or None
        Condition name -> the controller's config (None: controllers not checked).
    ctx : Context
        Receives the problems.
    """
    safety = specs.get("safety")
    if configs:
        _tactile_model(specs, configs, ctx)
    if robot is not None:
        if configs:
            _conditions_within_robot(raw, configs, robot, ctx)
        if safety is not None and safety.max_linear_accel > robot.max_linear_accel:
            ctx.bad_value(
                "safety", "max_linear_accel", safety.max_linear_accel,
                f"at most [robot].max_linear_accel = {robot.max_linear_accel:g} m/s^2",
            )
        _robot_within_stretch(robot, ctx)
    if safety is not None:
        _timing(specs.get("study"), safety, robot, ctx)
