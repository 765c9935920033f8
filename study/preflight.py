"""Preflight: open every device a session will use, measure it, and say plainly what is wrong.

``tacnav check`` prints the table; ``tacnav session`` runs the same checks
after its cheap folder and protocol checks and before anything is
registered, so a failed preflight leaves no participant row, no folder and
no spent condition order. The checks themselves (robot link, tactile sensor,
joystick, microphone, display, free disk) are in :mod:`study.preflight_checks`;
each opens its device, measures, closes it and returns a :class:`CheckResult`
(an error becomes a ``fail`` naming what to check, never an exception).

The robot and sensor checks wait on the devices (odometry, frames), so they
run at the same time, each in its own thread.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from study import preflight_checks as checks
from study.preflight_report import FAIL, PASS, WARN, CheckResult, PreflightReport

__all__ = [
    "DEVICES", "FAIL", "PASS", "WARN", "CheckResult", "PreflightReport", "PreflightRequest", "devices_for",
    "run_preflight",
]

log = logging.getLogger(__name__)

@dataclass(frozen=True, slots=True)
class PreflightRequest:
    """What to check.

    Attributes
    ----------
    protocol : study.protocol.Protocol
    robot : {"sim", "dds", "ros2"} or None
        None: no robot (calibration only).
    sensor : str or None
        A pyserial URL, ``"sim"``, or None (not needed).
    domain : int or None
        DDS domain for ``dds`` (default ``ROS_DOMAIN_ID``).
    joystick, microphone, display : bool
        Check these too.
    out : Path
        The study folder (its free disk space is checked).
    """

    protocol: Any
    robot: str | None
    sensor: str | None
    domain: int | None = None
    joystick: bool = False
    microphone: bool = False
    display: bool = True
    out: Path = Path(".")


#: The devices the preflight can check, by the names controllers give them.
DEVICES: tuple[str, ...] = ("sensor", "joystick", "microphone")


def devices_for(protocol: Any, conditions: Sequence[str], *, calibrated: bool = False) -> dict[str, bool]:
    """Which of :data:`DEVICES` a session with ``conditions`` still to run needs.

    Each condition's controller says which devices its live trial reads
    (:attr:`study.controllers.ControllerKind.devices`); the sensor is also
    needed while the participant is not calibrated (the calibration reads it).
    """
    from study.controllers import controller_kind

    needed: set[str] = set() if calibrated else {"sensor"}
    for condition in conditions:
        needed |= controller_kind(protocol.condition(condition)["controller"]).devices
    return {device: device in needed for device in DEVICES}


def _threaded(checks: Sequence[tuple[str, Callable[[], CheckResult]]]) -> list[CheckResult]:
    """Run each ``(name, check)`` in its own thread; one that raises becomes a ``fail`` (none should)."""
    results: list[CheckResult | None] = [None] * len(checks)

    def run(i: int, name: str, check: Callable[[], CheckResult]) -> None:
        try:
            results[i] = check()
        except Exception as exc:  # noqa: BLE001 - a preflight reports, it never crashes the caller
            log.exception("preflight check %s failed unexpectedly", name)
            results[i] = CheckResult(name, FAIL, f"unexpected error: {exc}")

    threads = [threading.Thread(target=run, args=(i, name, check), name=f"preflight-{name}", daemon=True)
               for i, (name, check) in enumerate(checks)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return [r for r in results if r is not None]


def run_preflight(request: PreflightRequest) -> PreflightReport:
    """Open, measure and close every device of ``request``; return the report (never raises for a device)."""
    waiting: list[tuple[str, Callable[[], CheckResult]]] = []
    robot, sensor = request.robot, request.sensor
    if robot is not None:
        waiting.append(("robot", lambda: checks.check_robot(request.protocol, robot, request.domain)))
    if sensor is not None:
        waiting.append(("sensor", lambda: checks.check_sensor(request.protocol, sensor)))
    results = _threaded(waiting)
    if request.joystick:
        results.append(checks.check_joystick(request.protocol))
    if request.microphone:
        results.append(checks.check_microphone(request.protocol))
    if request.display:
        results.append(checks.check_display())
    results.append(checks.check_disk(request.out))
    report = PreflightReport(tuple(results))
    log.info("preflight: %s", "ok" if report.ok else report.one_line())
    return report
