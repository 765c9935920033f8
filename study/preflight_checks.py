"""The preflight checks, one function per device (see :mod:`study.preflight`).

Each opens the device the way a session does, measures for about a second,
closes it and returns a :class:`~study.preflight_report.CheckResult`. Thresholds:

- robot link: odometry at no less than half ``[robot].odometry_rate_hz``,
  navigation mode confirmed by the driver, runstop released (a runstop state
  that is never reported is a warning);
- tactile sensor: tare (no touch), then frames at no less than 90 % of
  ``[calibration].sample_rate_hz``, at most 1 % of frames lost to CRC,
  length or format errors and 1 % to sequence gaps, none silent for
  :data:`SENSOR_SILENT_S`; dead taxels (saturated at the tare, or silent while
  others respond) and a gap between frames longer than the tactile
  condition's ``sensor_silence_s`` (where the robot would stop) are warnings;
- joystick: the protocol's device found, with the axes the protocol uses;
- microphone: opens and gives a level (dBFS);
- display: SDL opens a real display (its dummy driver is a warning);
- disk: at least :data:`MIN_FREE_BYTES` free where the study is written.
"""

from __future__ import annotations

import math
import shutil
import time
from pathlib import Path
from typing import Any

from study.preflight_report import FAIL, PASS, WARN, CheckResult

__all__ = [
    "MIN_FREE_BYTES",
    "check_disk",
    "check_display",
    "check_joystick",
    "check_microphone",
    "check_robot",
    "check_sensor",
]

MIN_FREE_BYTES = 1 << 30
"""Free disk a session needs (1 GiB; a session's folder is about 15 MB)."""

_MEASURE_S = 1.0
SENSOR_SILENT_S = 1.0
"""A sensor that sends no valid frame for this long fails the preflight (s)."""


def _odometry_rate(link: Any, seconds: float) -> float:
    """Distinct odometry samples per second over ``seconds`` (by their arrival times), Hz."""
    deadline = time.monotonic() + seconds
    stamps: list[float] = []
    while (left := deadline - time.monotonic()) > 0:
        sample = link.next_odometry(timeout=left)
        if sample is None:
            break
        stamps.append(sample.t)
    if len(stamps) < 2 or stamps[-1] <= stamps[0]:
        return 0.0
    return (len(stamps) - 1) / (stamps[-1] - stamps[0])


def check_robot(protocol: Any, robot: str, domain: int | None) -> CheckResult:
    """Contact the robot link: odometry rate, navigation mode, runstop state."""
    if robot == "sim":
        return CheckResult("robot", PASS, "simulated robot (sim link): nothing to contact",
                           {"link": "sim", "simulated": True})
    from interfaces.errors import DeviceError
    from interfaces.stretch import open_robot_link
    from interfaces.stretch.dds_config import describe_config, domain_from_env

    profile = describe_config()
    figures: dict[str, Any] = {"link": robot, "profile": profile}
    kwargs: dict[str, Any] = {}
    if robot == "dds":
        figures["domain"] = kwargs["domain"] = domain_from_env() if domain is None else domain
    try:
        link = open_robot_link(robot, protocol=protocol.raw, condition=protocol.study.conditions[0], **kwargs)
    except (DeviceError, ImportError, ValueError) as exc:
        return CheckResult("robot", FAIL, str(exc), figures)
    with link:
        rate = _odometry_rate(link, _MEASURE_S)
        runstopped = link.wait_runstop_state(timeout=_MEASURE_S)
        navigation = link.navigation_mode
    expected = protocol.robot.odometry_rate_hz
    figures.update(odometry_hz=round(rate, 2), navigation_mode=navigation, runstopped=runstopped)
    where = f"{robot} domain {figures['domain']}" if robot == "dds" else robot
    facts = (f"{where}: odometry {rate:.1f} Hz (expected about {expected:g}), navigation mode "
             f"{'switched' if navigation else 'NOT confirmed'}, runstop "
             f"{ {None: 'not reported', True: 'PRESSED', False: 'released'}[runstopped] }")
    problems = []
    if rate < 0.5 * expected:
        problems.append(f"odometry too slow (at least {0.5 * expected:g} Hz needed)")
    if not navigation:
        problems.append("the driver did not confirm navigation mode (on the robot: "
                        "ros2 service call /switch_to_navigation_mode std_srvs/srv/Trigger)")
    if runstopped:
        problems.append("release the runstop")
    if problems:
        return CheckResult("robot", FAIL, f"{facts}: {'; '.join(problems)}; {profile}", figures)
    status = WARN if runstopped is None else PASS
    return CheckResult("robot", status, f"{facts}; {profile}", figures)


def check_sensor(protocol: Any, url: str) -> CheckResult:
    """Open the sensor, tare it (no touch), measure frame rate, errors, gaps and dead taxels."""
    if url == "sim":
        return CheckResult("sensor", PASS, "simulated skin (--sensor sim)", {"url": "sim", "simulated": True})
    from interfaces.errors import SensorError
    from interfaces.tactile.serial_sensor import SerialTactileSensor

    figures: dict[str, Any] = {"url": url}
    try:
        with SerialTactileSensor(url, timeout_s=SENSOR_SILENT_S) as sensor:
            sensor.reset_input()  # what piled up before the port was opened is not the frame rate
            sensor.record_tare(50)
            stamps = []
            deadline = time.monotonic() + _MEASURE_S
            while time.monotonic() < deadline:
                stamps.append(sensor.read_raw()[0])
            stats, dead = sensor.stats, sensor.dead_taxels
    except SensorError as exc:
        return CheckResult("sensor", FAIL, f"{exc}; check the cable and the --sensor URL", figures)
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 and stamps[-1] > stamps[0] else 0.0
    gap = max((b - a for a, b in zip(stamps, stamps[1:], strict=False)), default=0.0)
    bad = stats.crc_errors + stats.length_errors + stats.malformed
    figures.update(frame_hz=round(rate, 2), longest_gap_s=round(gap, 3), frames=stats.frames,
                   crc_errors=stats.crc_errors, length_errors=stats.length_errors, malformed=stats.malformed,
                   seq_gaps=stats.seq_gaps,
                   frames_lost=stats.frames_lost, dead_taxels=[list(d) for d in dead])
    facts = (f"{url}: {rate:.1f} Hz (longest gap {1000 * gap:.0f} ms), {stats.crc_errors} CRC errors, "
             f"{stats.seq_gaps} gaps ({stats.frames_lost} frames lost) in {stats.frames} frames; dead taxels "
             f"after the tare: {', '.join(f'({r}, {c})' for r, c in dead) or 'none'}")
    needed = 0.9 * protocol.calibration.sample_rate_hz
    problems = []
    if rate < needed:
        problems.append(f"frame rate below {needed:g} Hz")
    if bad > 0.01 * max(stats.frames, 1):
        problems.append(f"{bad} bad frames (CRC, length, format): more than 1 %")
    if stats.frames_lost > 0.01 * max(stats.frames, 1):
        problems.append(f"{stats.frames_lost} frames lost: more than 1 %")
    if problems:
        return CheckResult("sensor", FAIL, f"{facts}: {'; '.join(problems)}", figures)
    silence = _sensor_silence_s(protocol)
    if gap > silence:
        return CheckResult("sensor", WARN, f"{facts}: a gap longer than sensor_silence_s = {silence:g} s "
                                           "(the robot would stop)", figures)
    return CheckResult("sensor", WARN if dead else PASS, facts, figures)


def _sensor_silence_s(protocol: Any) -> float:
    config = _condition_config(protocol, "tactile")
    return float(config.sensor_silence_s) if config is not None else 0.2


def _condition_config(protocol: Any, kind: str) -> Any:
    for name in protocol.study.conditions:
        if protocol.condition(name)["controller"] == kind:
            return protocol.controller_config(name)
    return None


def check_joystick(protocol: Any) -> CheckResult:
    """The protocol's joystick: found, and with the axes the protocol maps."""
    from interfaces.errors import JoystickError
    from interfaces.joystick import JoystickConfig, JoystickController

    config = _condition_config(protocol, "joystick") or JoystickConfig()
    controller = JoystickController(config)
    try:
        controller.start()
    except JoystickError as exc:
        return CheckResult("joystick", FAIL, str(exc))
    try:
        name, axes = controller.name, controller.n_axes
    finally:
        controller.stop()
    return CheckResult("joystick", PASS, f"{name!r}, {axes} axes", {"name": name, "axes": axes})


def check_microphone(protocol: Any) -> CheckResult:
    """The microphone the voice condition listens to: opens, and its level (dBFS)."""
    from interfaces.errors import RecognizerError
    from interfaces.voice import VoiceConfig, microphone_level

    config = _condition_config(protocol, "voice") or VoiceConfig()
    try:
        level = microphone_level(config, seconds=0.5)
    except RecognizerError as exc:
        return CheckResult("microphone", FAIL, str(exc))
    db = "silent" if math.isinf(level.dbfs) else f"{level.dbfs:.1f} dBFS"
    return CheckResult("microphone", PASS, f"{level.name!r}: level {db} over 0.5 s",
                       {"name": level.name, "level_dbfs": level.dbfs})


def check_display() -> CheckResult:
    """The display the console and the participant's screens open on."""
    import os

    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    try:
        pygame.display.init()
        driver = pygame.display.get_driver()
        info = pygame.display.Info()
        size = (int(info.current_w), int(info.current_h))
    except pygame.error as exc:
        return CheckResult("display", FAIL, f"no display: {exc} (set DISPLAY, or run on the lab laptop's desktop)")
    figures = {"driver": driver, "size": list(size)}
    if driver in ("dummy", "offscreen"):
        return CheckResult("display", WARN, f"SDL {driver} driver: screens are drawn off-screen, nobody sees them",
                           figures)
    return CheckResult("display", PASS, f"SDL {driver}, {size[0]} x {size[1]}", figures)


def check_disk(out: Path) -> CheckResult:
    """Free space where the study folder is (or will be) written."""
    where = Path(out).absolute()
    while not where.exists():
        where = where.parent
    free = shutil.disk_usage(where).free
    figures = {"path": str(where), "free_bytes": free}
    summary = f"{free / 2**30:.1f} GiB free in {where}"
    if free < MIN_FREE_BYTES:
        return CheckResult("disk", FAIL, f"{summary}: a session needs {MIN_FREE_BYTES / 2**30:g} GiB", figures)
    return CheckResult("disk", PASS, summary, figures)
