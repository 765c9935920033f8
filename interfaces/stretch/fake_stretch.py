"""A stand-in for stretch_driver on DDS: Twist in, the ``sim`` base model, odometry out.

Behaves like stretch_driver for the base: it subscribes to
``/stretch/cmd_vel`` (only obeyed in navigation mode), runs the same
:class:`~interfaces.stretch.kinematics.DiffDriveBase` model as the ``sim`` link
(limits, 0.5 s command timeout) in real time, publishes ``/odom`` at 30 Hz
(stamped with wall-clock time, as ROS does), ``/is_runstopped`` and ``/mode``,
and serves ``/switch_to_navigation_mode`` and ``/switch_to_position_mode``
(``std_srvs/srv/Trigger``) and ``/runstop`` (``std_srvs/srv/SetBool``, as
stretch_driver does: ``data=true`` stops the base at once and ignores Twists
until ``data=false``, which returns to the mode before; the base then stays
still until the next Twist). ``tacnav fake-stretch`` runs it as a process.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from types import ModuleType
from typing import Any

from interfaces.stretch.kinematics import BaseParams, DiffDriveBase
from interfaces.types import Velocity

__all__ = ["FakeStretch"]

log = logging.getLogger(__name__)


class FakeStretch:
    """The stand-in driver (DDS entities made in :meth:`run`).

    Parameters
    ----------
    domain : int
        DDS domain id.
    params : BaseParams, optional
        The base model's limits and rates (default: the Stretch 3's).
    mode : {"navigation", "position"}
        Start mode. stretch_driver starts in position mode, where Twists are
        ignored until ``/switch_to_navigation_mode`` is called.
    """

    def __init__(self, domain: int, params: BaseParams | None = None, mode: str = "position") -> None:
        if mode not in ("navigation", "position"):
            raise ValueError(f"mode {mode!r}: expected 'navigation' or 'position'")
        self.domain = domain
        self.params = params if params is not None else BaseParams()
        self.mode = mode
        self.twists = 0
        self.ignored = 0
        self.runstopped = False
        self._runstop_changed = False

    def _switch(self, mode: str) -> Callable[[], tuple[bool, str]]:
        def handler() -> tuple[bool, str]:
            self.mode = mode
            log.info("now in %s mode", mode)
            return True, f"Now in {mode} mode."

        return handler

    def _runstop(self, pressed: bool) -> tuple[bool, str]:
        """``/runstop``: as stretch_driver's runstop_service_callback answers."""
        if pressed != self.runstopped:
            self.runstopped = pressed
            self._runstop_changed = True
            log.warning("runstop %s", "pressed: the base stops" if pressed else "released")
        return True, f"is_runstopped: {pressed}"

    def run(self, stop: threading.Event, ready: Callable[[], None] | None = None) -> None:
        """Serve until ``stop`` is set; call ``ready()`` once the DDS entities exist."""
        from cyclonedds.core import Policy, Qos
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic
        from cyclonedds.util import duration

        from interfaces.stretch import dds_messages as msg
        from interfaces.stretch.dds import CMD_VEL_TOPIC, NAVIGATION_SERVICE, ODOM_TOPIC, dds_topic
        from interfaces.stretch.dds_service import SetBoolServer, TriggerServer

        dp = DomainParticipant(self.domain)
        plain = Policy.DataRepresentation(use_cdrv0_representation=True)
        # stretch_driver's QoS: rclpy defaults with depth 1 (reliable, volatile).
        qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.History.KeepLast(1), plain)
        cmd = DataReader(dp, Topic(dp, dds_topic(CMD_VEL_TOPIC), msg.Twist), Qos(Policy.History.KeepLast(10), base=qos))
        odom = DataWriter(dp, Topic(dp, dds_topic(ODOM_TOPIC), msg.Odometry), qos)
        runstop = DataWriter(dp, Topic(dp, dds_topic("/is_runstopped"), msg.Bool), qos)
        mode_pub = DataWriter(dp, Topic(dp, dds_topic("/mode"), msg.String), qos)
        services = [
            TriggerServer(dp, NAVIGATION_SERVICE, self._switch("navigation")),
            TriggerServer(dp, "/switch_to_position_mode", self._switch("position")),
            SetBoolServer(dp, "/runstop", self._runstop),
        ]
        base = DiffDriveBase(self.params, t0=time.monotonic())
        period = 1.0 / self.params.odometry_rate_hz
        log.info("fake-stretch on domain %d, %s mode", self.domain, self.mode)
        if ready is not None:
            ready()
        next_t = time.monotonic()
        while not stop.is_set():
            now = time.monotonic()
            if self._runstop_changed:
                self._runstop_changed = False
                if self.runstopped:
                    base.halt()  # the motors stop at once
                    base.command(Velocity.ZERO, now)
            for twist in cmd.take(N=10):
                if not isinstance(twist, msg.Twist):
                    continue
                if self.mode == "navigation" and not self.runstopped:
                    self.twists += 1
                    base.command(Velocity(twist.linear.x, twist.angular.z), now)
                else:
                    self.ignored += 1
                    if self.ignored == 1:
                        log.warning("must be in navigation mode to receive a twist on cmd_vel (mode=%s)", self.mode)
            base.advance_to(now)
            odom.write(self._odometry(base, msg))
            runstop.write(msg.Bool(self.runstopped))
            mode_pub.write(msg.String("runstopped" if self.runstopped else self.mode))
            for service in services:
                service.poll()
            next_t += period
            stop.wait(max(next_t - time.monotonic(), 0.0))
        log.info("fake-stretch stopping (%d twists obeyed, %d ignored)", self.twists, self.ignored)

    @staticmethod
    def _odometry(base: DiffDriveBase, msg: ModuleType) -> Any:
        """The ``nav_msgs/msg/Odometry`` stretch_driver would publish now (``msg``: dds_messages)."""
        wall = time.time()
        sec = int(wall)
        x, y, yaw = base.pose
        odometry = msg.Odometry()
        odometry.header = msg.Header(msg.Time(sec, int((wall - sec) * 1e9)), "odom")
        odometry.child_frame_id = "base_link"
        odometry.pose.pose.position = msg.Point(x, y, 0.0)
        odometry.pose.pose.orientation = msg.Quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        odometry.twist.twist.linear.x = base.velocity.linear
        odometry.twist.twist.angular.z = base.velocity.angular
        return odometry
