"""The ``dds`` robot link: ROS 2 on the wire, no ROS install (Cyclone DDS).

Speaks to stretch_driver (or ``tacnav fake-stretch``) exactly as a ROS 2 node
would: the DDS topic and type names ROS 2 uses, plain CDR, QoS compatible with
the driver's defaults.

================================  =====================================  =========================
ROS 2                             DDS topic / type                       QoS here
================================  =====================================  =========================
``/stretch/cmd_vel`` (out)        ``rt/stretch/cmd_vel``,                reliable, volatile,
                                  ``geometry_msgs::msg::dds_::Twist_``   keep last 1
``/odom`` (in)                    ``rt/odom``,                           best effort (matches a
                                  ``nav_msgs::msg::dds_::Odometry_``     reliable or best-effort
                                                                         driver), keep last 10
``/tacnav/intent`` (out)          ``std_msgs::msg::dds_::String_``       reliable, keep last 10
``/tacnav/tactile`` (out)         ``std_msgs::msg::dds_::                reliable, keep last 5
                                  Float32MultiArray_`` (11 x 5)
``/is_runstopped`` (in)           ``std_msgs::msg::dds_::Bool_``         best effort, keep last 10
``/mode`` (in)                    ``std_msgs::msg::dds_::String_``       best effort, keep last 10
``/switch_to_navigation_mode``    ``rq/...Request`` / ``rr/...Reply``    rmw's service defaults
================================  =====================================  =========================

The domain id comes from the ``domain`` argument or ``ROS_DOMAIN_ID``; the
Cyclone profile from ``config`` or ``CYCLONEDDS_URI`` (see
:mod:`interfaces.stretch.dds_config`). The trial loop drives it as any live
link (see :mod:`interfaces.stretch.live`): ``send`` at 20 Hz, the link's own
thread republishes at 20 Hz, ``send`` raises RobotLinkError while the robot is
lost.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from types import ModuleType, SimpleNamespace
from typing import TYPE_CHECKING, Any

from numpy.typing import ArrayLike

from interfaces.clock import Clock
from interfaces.errors import OptionalDependencyError, RobotLinkError
from interfaces.events import EventSink, null_sink
from interfaces.stretch.dds_config import check_domain, describe_config, domain_from_env
from interfaces.stretch.live import LiveLink
from interfaces.stretch.safety import SafetyLimits
from interfaces.types import Intent, TactileFrame, Velocity

if TYPE_CHECKING:
    from cyclonedds.sub import DataReader

__all__ = [
    "CMD_VEL_TOPIC",
    "NAVIGATION_SERVICE",
    "ODOM_TOPIC",
    "RUNSTOP_SERVICE",
    "DdsLink",
    "dds_topic",
    "tactile_message",
    "yaw_from_quaternion",
]

log = logging.getLogger(__name__)

CMD_VEL_TOPIC = "/stretch/cmd_vel"
ODOM_TOPIC = "/odom"
INTENT_TOPIC = "/tacnav/intent"
TACTILE_TOPIC = "/tacnav/tactile"
RUNSTOP_TOPIC = "/is_runstopped"
MODE_TOPIC = "/mode"
RUNSTOP_SERVICE = "/runstop"
NAVIGATION_SERVICE = "/switch_to_navigation_mode"
NAVIGATION_COMMAND = "ros2 service call /switch_to_navigation_mode std_srvs/srv/Trigger"


def dds_topic(ros_name: str) -> str:
    """The DDS topic name of a ROS 2 topic (``/odom`` -> ``rt/odom``)."""
    return "rt/" + ros_name.lstrip("/")


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Heading (rad) of a quaternion, rotation about z."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _import_cyclonedds() -> SimpleNamespace:
    """The cyclonedds classes the link uses, and the messages (``.msg``: :mod:`interfaces.stretch.dds_messages`).

    Raises
    ------
    OptionalDependencyError
        If cyclonedds cannot be imported.
    """
    try:
        from cyclonedds.core import Listener, Policy, Qos
        from cyclonedds.domain import Domain, DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic
        from cyclonedds.util import duration

        from interfaces.stretch import dds_messages as msg
    except ImportError as exc:
        raise OptionalDependencyError(f"the dds link needs the cyclonedds package: {exc}") from exc
    return SimpleNamespace(Listener=Listener, Policy=Policy, Qos=Qos, Domain=Domain,
                           DomainParticipant=DomainParticipant, DataWriter=DataWriter, DataReader=DataReader,
                           Topic=Topic, duration=duration, msg=msg)


class DdsLink(LiveLink):
    """A Stretch base over ROS 2's DDS wire protocol (Cyclone DDS, no rclpy).

    Parameters
    ----------
    limits : SafetyLimits
        The safety gate's limits.
    domain : int, optional
        DDS domain id (default: ``ROS_DOMAIN_ID``, else 0).
    config : str, optional
        A Cyclone DDS configuration (XML text or ``file://`` URI) for this
        domain; default: whatever ``CYCLONEDDS_URI`` says.
    clock : Clock, optional
        Time source (default: monotonic).
    events : EventSink, optional
        Receives ``safety`` and ``fault`` events.
    odometry_timeout_s, startup_s : float
        Lost after this long without odometry; no odometry this long after the
        start is an error naming what to check (s).
    max_linear, max_angular : float
        The base's top speeds for the odometry jump check (m/s, rad/s).
    switch_to_navigation : bool
        Call ``/switch_to_navigation_mode`` first (a failure is logged with the
        ROS command to run instead).
    wait : bool
        Block in the constructor until the first odometry (at most ``startup_s``).

    Raises
    ------
    RobotLinkError
        With ``wait``, when no odometry arrives within ``startup_s``.
    """

    def __init__(
        self,
        limits: SafetyLimits,
        *,
        domain: int | None = None,
        config: str | None = None,
        clock: Clock | None = None,
        events: EventSink = null_sink,
        odometry_timeout_s: float = 0.6,
        startup_s: float = 2.0,
        max_linear: float = 0.3,
        max_angular: float = 1.0,
        switch_to_navigation: bool = True,
        wait: bool = True,
    ) -> None:
        super().__init__(
            limits,
            clock=clock,
            events=events,
            odometry_timeout_s=odometry_timeout_s,
            startup_s=startup_s,
            max_linear=max_linear,
            max_angular=max_angular,
        )
        self.domain = domain_from_env() if domain is None else check_domain(domain)
        self.navigation_mode: bool | None = None  # None: not asked
        self._entities_up = False
        started = time.monotonic()
        self._open(config)
        try:
            self._switch_requested = switch_to_navigation
            if switch_to_navigation:
                self.switch_to_navigation_mode(timeout=startup_s)
            self._begin()
            if wait:
                # One startup budget for both: a silent domain fails after about startup_s.
                self.wait_for_odometry(max(startup_s - (time.monotonic() - started), 0.25))
        except BaseException:
            self.close()
            raise

    def _open(self, config: str | None) -> None:
        dds = _import_cyclonedds()
        msg = self._msg = dds.msg
        try:
            self._domain = dds.Domain(self.domain, config) if config is not None else None
            self._participant = dp = dds.DomainParticipant(self.domain)
            plain = dds.Policy.DataRepresentation(use_cdrv0_representation=True)
            cmd_qos = dds.Qos(
                dds.Policy.Reliability.Reliable(dds.duration(milliseconds=50)),
                dds.Policy.Durability.Volatile,
                dds.Policy.History.KeepLast(1),
                plain,
            )
            self._cmd = dds.DataWriter(dp, dds.Topic(dp, dds_topic(CMD_VEL_TOPIC), msg.Twist), cmd_qos)
            self._intent = dds.DataWriter(
                dp,
                dds.Topic(dp, dds_topic(INTENT_TOPIC), msg.String),
                dds.Qos(dds.Policy.Reliability.Reliable(dds.duration(milliseconds=10)),
                        dds.Policy.History.KeepLast(10), plain),
            )
            self._tactile = dds.DataWriter(
                dp,
                dds.Topic(dp, dds_topic(TACTILE_TOPIC), msg.Float32MultiArray),
                dds.Qos(dds.Policy.Reliability.Reliable(dds.duration(milliseconds=10)),
                        dds.Policy.History.KeepLast(5), plain),
            )
            self._open_readers(dds, dp, plain)
        except Exception as exc:
            raise RobotLinkError(
                f"could not start DDS on domain {self.domain}: {exc}; {describe_config()}"
            ) from exc
        self._entities_up = True
        log.info("dds link on domain %d (%s)", self.domain, describe_config())

    def _open_readers(self, dds: SimpleNamespace, dp: Any, plain: Any) -> None:
        """The run-stop, mode and odometry readers (best effort, the last 10), each with its listener."""
        qos = dds.Qos(
            dds.Policy.Reliability.BestEffort, dds.Policy.Durability.Volatile, dds.Policy.History.KeepLast(10), plain
        )

        def reader(topic: str, kind: Any, on_data: Callable[[Any], None]) -> Any:
            return dds.DataReader(dp, dds.Topic(dp, dds_topic(topic), kind), qos,
                                  listener=dds.Listener(on_data_available=on_data))

        self._runstop = reader(RUNSTOP_TOPIC, dds.msg.Bool, self._on_runstop_data)
        self._mode = reader(MODE_TOPIC, dds.msg.String, self._on_mode_data)
        self._odom = reader(ODOM_TOPIC, dds.msg.Odometry, self._on_odometry)

    # -- navigation mode ----------------------------------------------------

    def switch_to_navigation_mode(self, timeout: float = 2.0) -> bool:
        """Call ``/switch_to_navigation_mode``; True if the driver said it switched.

        A failure does not raise: it is logged (with the ROS command to run
        instead) and :attr:`navigation_mode` stays False.
        """
        from interfaces.stretch.dds_service import TriggerClient

        if not self._entities_up:
            return False
        try:
            success, message = TriggerClient(self._participant, NAVIGATION_SERVICE).call(timeout)
        except TimeoutError as exc:
            log.warning("%s; if the base does not move, run on the robot: %s", exc, NAVIGATION_COMMAND)
            self.navigation_mode = False
            return False
        self.navigation_mode = bool(success)
        log.log(logging.INFO if success else logging.WARNING, "navigation mode: %s (%s)", success, message)
        return self.navigation_mode

    def request_runstop(self, pressed: bool = True, timeout: float = 1.0) -> tuple[bool, str]:
        """Call the robot's ``/runstop`` (``std_srvs/srv/SetBool``): ``(success, message)``; never raises.

        ``pressed=True`` runstops the robot as its button does (the driver then
        reports ``/is_runstopped``, which latches this link's gate too).
        """
        from interfaces.stretch.dds_service import SetBoolClient

        if not self._entities_up:
            return False, "the link is closed"
        try:
            return SetBoolClient(self._participant, RUNSTOP_SERVICE).call(timeout, data=pressed)
        except TimeoutError as exc:
            return False, str(exc)

    def hint(self) -> str:
        mode = {None: "not requested", True: "switched", False: "NOT confirmed"}[self.navigation_mode]
        return (
            f"check that stretch_driver (or `tacnav fake-stretch --domain {self.domain}`) is running on DDS "
            f"domain {self.domain} (ROS_DOMAIN_ID) and publishing /odom; {describe_config()}; "
            f"navigation mode {mode} (on the robot: {NAVIGATION_COMMAND})"
        )

    # -- wire ---------------------------------------------------------------

    def _on_odometry(self, reader: DataReader[Any]) -> None:  # samples of the runtime-built ROS 2 types
        for sample in reader.take(N=10):
            if not isinstance(sample, self._msg.Odometry):
                continue  # a dispose or no-writers notice
            stamp_ns = sample.header.stamp.sec * 10**9 + sample.header.stamp.nanosec  # kept as the robot sent it
            p, q = sample.pose.pose.position, sample.pose.pose.orientation
            t = sample.twist.twist
            self.monitor.accept(
                stamp_ns * 1e-9, p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w), t.linear.x, t.angular.z,
                stamp_ns=stamp_ns,
            )

    def _on_runstop_data(self, reader: DataReader[Any]) -> None:
        for sample in reader.take(N=10):
            if isinstance(sample, self._msg.Bool):
                self._on_runstop(sample.data)

    def _on_mode_data(self, reader: DataReader[Any]) -> None:
        for sample in reader.take(N=10):
            if isinstance(sample, self._msg.String):
                self._on_mode(sample.data)

    def _write_twist(self, velocity: Velocity) -> None:
        if not self._entities_up:
            return
        msg = self._msg
        self._cmd.write(msg.Twist(msg.Vector3(velocity.linear, 0.0, 0.0), msg.Vector3(0.0, 0.0, velocity.angular)))

    def _write_intent(self, intent: Intent) -> None:
        if self._entities_up:
            self._intent.write(self._msg.String(Intent(intent).value))

    def _write_tactile(self, frame: TactileFrame) -> None:
        if self._entities_up:
            self._tactile.write(tactile_message(frame.taxels, self._msg))

    def _release(self) -> None:
        if not self._entities_up:
            return
        self._entities_up = False
        self._odom.set_listener(None)  # no callbacks into a half-closed link
        self._runstop.set_listener(None)
        self._mode.set_listener(None)
        for name in ("_odom", "_runstop", "_mode", "_cmd", "_intent", "_tactile", "_participant", "_domain"):
            setattr(self, name, None)


def tactile_message(taxels: ArrayLike, msg: ModuleType | None = None) -> Any:
    """A ``std_msgs/msg/Float32MultiArray`` for one (rows, cols) tactile frame, row-major.

    ``msg`` is the :mod:`~interfaces.stretch.dds_messages` module (imported when not given).
    """
    import numpy as np

    if msg is None:
        from interfaces.stretch import dds_messages

        msg = dds_messages
    array = np.asarray(taxels, dtype=np.float32)
    if array.ndim != 2:
        raise ValueError(f"tactile frame of shape {array.shape!r}: expected (rows, cols)")
    rows, cols = array.shape
    dims = [msg.MultiArrayDimension("rows", rows, rows * cols), msg.MultiArrayDimension("cols", cols, cols)]
    return msg.Float32MultiArray(msg.MultiArrayLayout(dims, 0), array.ravel().tolist())
