"""Robot-link figures: DDS round trip on loopback, sim speed, sim vs fake-stretch drift.

- ``dds_round_trip_ms``: from ``link.send`` of a first non-zero command (robot
  at rest, sent at a random phase of the stand-in's loop) to the arrival of
  the first ``/odom`` showing motion, with ``tacnav fake-stretch`` in a
  subprocess on the loopback profile. Includes the wait for the stand-in's
  30 Hz loop (0 to 33 ms), as the real driver's 30 Hz loop would add its own.
- ``sim_3min_trial_cpu_s``: CPU time to simulate a 3-minute trial of the pilot
  room at 20 Hz control (ManualClock, faster than real time).
- ``drift_*``: the same command sequence through the ``sim`` link and through
  the ``dds`` link to fake-stretch; the difference of the final odometry poses.
- ``dds_loss_noticed_s``: fake-stretch killed while the link drives at 20 Hz;
  from the kill to the first ``send`` that raises ``RobotLinkError`` (the
  protocol's ``odometry_timeout_s`` is 0.6 s; its comment says noticed within 1 s).
"""

from __future__ import annotations

import math
import os
import random
import selectors
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from interfaces.compat import tomllib
from interfaces.types import Pose2D, Velocity
from study.protocol import DEFAULT_PROTOCOL

if TYPE_CHECKING:
    from interfaces.stretch.safety import SafetyLimits

PROTOCOL = DEFAULT_PROTOCOL
PERIOD = 0.05  # 20 Hz control

# (command, seconds): straight, arc left, turn right in place, straight, stop.
SEQUENCE: tuple[tuple[Velocity, float], ...] = (
    (Velocity(0.15, 0.0), 2.0),
    (Velocity(0.15, 0.3), 2.0),
    (Velocity(0.0, -0.5), 1.5),
    (Velocity(0.1, 0.0), 1.5),
    (Velocity.ZERO, 1.0),
)


def _limits() -> SafetyLimits:
    from interfaces.stretch.safety import SafetyLimits

    return SafetyLimits(max_linear=0.15, max_angular=0.5, max_linear_accel=0.5)


def run_sequence(
    send: Callable[[Velocity], None], advance: Callable[[float], None], sequence: Sequence[tuple[Velocity, float]]
) -> None:
    """Send each command at 20 Hz for its duration; ``advance(dt)`` waits or steps 0.05 s."""
    for velocity, seconds in sequence:
        for _ in range(round(seconds / PERIOD)):
            send(velocity)
            advance(PERIOD)


def sim_final_pose(sequence: Sequence[tuple[Velocity, float]] = SEQUENCE) -> Pose2D:
    """Final odometry pose after ``sequence`` through the sim link (free space)."""
    from interfaces.stretch.sim import SimLink

    link = SimLink(_limits())
    run_sequence(link.send, link.step, sequence)
    odom = link.latest_odometry()
    assert odom is not None
    return odom.pose


def start_fake_stretch(domain: int, *extra: str, timeout: float = 20.0) -> subprocess.Popen[str]:
    """``tacnav fake-stretch`` in a subprocess (loopback profile), once it says it is ready."""
    from interfaces.stretch.dds_config import use_loopback_profile

    use_loopback_profile()
    proc = subprocess.Popen(
        [sys.executable, "-m", "study.cli", "fake-stretch", "--domain", str(domain), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=dict(os.environ),
    )
    assert proc.stdout is not None
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        ready = bool(sel.select(timeout)) and "ready" in proc.stdout.readline()
    if not ready:
        proc.kill()
        proc.wait()
        raise RuntimeError(f"fake-stretch did not start on domain {domain} within {timeout} s")
    return proc


_NEVER_SET = threading.Event()


def _pace(dt: float) -> None:
    _NEVER_SET.wait(dt)  # never set: a real-time pause of dt s


class Pacer:
    """Real-time ``advance(dt)`` on an absolute schedule, so pauses do not add up."""

    def __init__(self) -> None:
        self._next: float | None = None
        self._tick = threading.Event()

    def __call__(self, dt: float) -> None:
        now = time.monotonic()
        self._next = (now if self._next is None else self._next) + dt
        self._tick.wait(max(self._next - now, 0.0))


def dds_final_pose(domain: int, sequence: Sequence[tuple[Velocity, float]] = SEQUENCE) -> Pose2D:
    """Final odometry pose after ``sequence`` through the dds link to a fresh fake-stretch."""
    from interfaces.stretch.dds import DdsLink
    from interfaces.stretch.kinematics import relative

    proc = start_fake_stretch(domain, "--mode", "navigation")
    try:
        with DdsLink(_limits(), domain=domain, switch_to_navigation=False) as link:
            origin = link.wait_for_odometry().pose
            run_sequence(link.send, Pacer(), sequence)
            odom = link.latest_odometry()
            assert odom is not None
            return relative(origin, odom.pose)
    finally:
        proc.kill()
        proc.wait()


def round_trips(domain: int, n: int) -> list[float]:
    """``n`` command-to-odometry round trips (s), each from rest."""
    from interfaces.stretch.dds import DdsLink

    proc = start_fake_stretch(domain, "--mode", "navigation")
    samples: list[float] = []
    rng = random.Random(0)
    try:
        with DdsLink(_limits(), domain=domain, switch_to_navigation=False) as link:
            for _ in range(n):
                # Come to rest: zeros until odometry reports no motion.
                deadline = time.monotonic() + 3.0
                while time.monotonic() < deadline:
                    link.send(Velocity.ZERO)
                    odom = link.next_odometry(0.5)
                    if odom is not None and odom.linear == 0.0 and odom.angular == 0.0:
                        break
                # Desynchronise from the stand-in's 30 Hz loop (we just woke on its odometry):
                # a trial loop's 20 Hz commands meet that loop at any phase.
                _pace(rng.uniform(0.0, 1.0 / 30.0))
                sent = time.monotonic()
                link.send(Velocity(0.1, 0.0))
                while (odom := link.next_odometry(1.0)) is not None and odom.linear == 0.0:
                    pass
                if odom is None:
                    raise RuntimeError("no odometry showing motion within 1 s")
                samples.append(odom.t - sent)
    finally:
        proc.kill()
        proc.wait()
    return samples


def loss_noticed(domain: int, n: int) -> list[float]:
    """``n`` times: a fresh fake-stretch, 1 s of driving, then the stand-in killed; s until ``send`` raises."""
    from interfaces.errors import RobotLinkError
    from interfaces.stretch.dds import DdsLink

    out: list[float] = []
    for _ in range(n):
        proc = start_fake_stretch(domain, "--mode", "navigation")
        try:
            with DdsLink(_limits(), domain=domain, switch_to_navigation=False) as link:
                pace = Pacer()
                run_sequence(link.send, pace, ((Velocity(0.1, 0.0), 1.0),))
                proc.kill()
                killed = time.monotonic()
                while time.monotonic() - killed < 10.0:
                    try:
                        link.send(Velocity(0.1, 0.0))
                    except RobotLinkError:
                        out.append(time.monotonic() - killed)
                        break
                    pace(PERIOD)
                else:
                    raise RuntimeError("the link did not notice the lost stand-in within 10 s")
        finally:
            proc.kill()
            proc.wait()
    return out


def run(quick: bool) -> dict[str, object]:
    from interfaces.stretch import open_robot_link
    from interfaces.stretch.dds_config import use_loopback_profile

    use_loopback_profile()  # before this process's first DDS participant; inherited by fake-stretch

    with PROTOCOL.open("rb") as f:
        protocol = tomllib.load(f)
    domain = 150 + os.getpid() % 50

    # Sim speed: a 3-minute trial in the pilot room (joystick limits, weaving).
    link = open_robot_link("sim", protocol=protocol, condition="joystick")
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for k in range(round(180.0 / PERIOD)):
        link.send(Velocity(0.1, 0.3 if (k // 40) % 2 else -0.3))
        link.step(PERIOD)
        link.latest_odometry()
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0

    trips = sorted(round_trips(domain, 10 if quick else 60))
    p99 = trips[min(len(trips) - 1, math.ceil(0.99 * len(trips)) - 1)]

    sim = sim_final_pose()
    dds = dds_final_pose(domain)
    lost = loss_noticed(domain, 1 if quick else 5)
    return {
        "dds_round_trip_ms_median": round(statistics.median(trips) * 1e3, 2),
        "dds_round_trip_ms_p99": round(p99 * 1e3, 2),
        "dds_round_trip_ms_min": round(trips[0] * 1e3, 2),
        "dds_round_trip_n": len(trips),
        "sim_3min_trial_cpu_s": round(cpu, 3),
        "sim_3min_trial_wall_s": round(wall, 3),
        "sim_realtime_factor": round(180.0 / wall, 1),
        "drift_sequence_s": sum(s for _, s in SEQUENCE),
        "drift_sim_final_pose": [round(v, 4) for v in sim],
        "drift_dds_final_pose": [round(v, 4) for v in dds],
        "drift_position_m": round(math.hypot(sim.x - dds.x, sim.y - dds.y), 4),
        "drift_yaw_rad": round(abs(math.remainder(sim.yaw - dds.yaw, 2 * math.pi)), 4),
        "dds_loss_noticed_s_median": round(statistics.median(lost), 3),
        "dds_loss_noticed_s_max": round(max(lost), 3),
        "dds_loss_n": len(lost),
    }
