"""The ``ros2`` robot link: a thin rclpy node, for running on the robot's computer.

Same names and behaviour as the ``dds`` link (all logic lives in
:class:`~interfaces.stretch.live.LiveLink`); only the middleware differs:
rclpy publishers, subscriptions and a service client, spun by a
single-threaded executor in a background thread. Needs a sourced ROS 2
(Humble or Jazzy); ``rclpy`` is imported when the link is made.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

from interfaces.clock import Clock
from interfaces.errors import OptionalDependencyError
from interfaces.events import EventSink, null_sink
from interfaces.stretch.dds import (
    CMD_VEL_TOPIC,
    INTENT_TOPIC,
    NAVIGATION_COMMAND,
    NAVIGATION_SERVICE,
    ODOM_TOPIC,
    RUNSTOP_SERVICE,
    RUNSTOP_TOPIC,
    TACTILE_TOPIC,
    yaw_from_quaternion,
)
from interfaces.stretch.live import LiveLink
from interfaces.stretch.safety import SafetyLimits
from interfaces.types import Intent, TactileFrame, Velocity

__all__ = ["Ros2Link"]

log = logging.getLogger(__name__)


def _import_ros2() -> tuple[Any, dict[str, Any]]:
    """rclpy and the ROS 2 message, service, QoS and executor types the link uses, by name.

    Raises
    ------
    OptionalDependencyError
        If rclpy or a ROS 2 message package cannot be imported.
    """
    try:
        import rclpy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Bool, Float32MultiArray, MultiArrayDimension, String
        from std_srvs.srv import SetBool, Trigger
    except ImportError as exc:
        raise OptionalDependencyError(
            f"the ros2 link needs rclpy and the ROS 2 message packages (source ROS 2 Humble or Jazzy): {exc}"
        ) from exc
    return rclpy, {
        "Twist": Twist, "String": String, "Float32MultiArray": Float32MultiArray,
        "MultiArrayDimension": MultiArrayDimension, "Trigger": Trigger, "SetBool": SetBool,
        "Odometry": Odometry, "Bool": Bool, "QoSProfile": QoSProfile, "ReliabilityPolicy": ReliabilityPolicy,
        "SingleThreadedExecutor": SingleThreadedExecutor,
    }


class Ros2Link(LiveLink):
    """A Stretch base through rclpy. Parameters as :class:`~interfaces.stretch.dds.DdsLink`,
    plus ``node_name``; the domain comes from ``ROS_DOMAIN_ID`` as for any ROS 2 node.

    Raises
    ------
    OptionalDependencyError
        If rclpy (or the ROS 2 message packages) cannot be imported.
    RobotLinkError
        With ``wait``, when no odometry arrives within ``startup_s``.
    """

    def __init__(
        self,
        limits: SafetyLimits,
        *,
        clock: Clock | None = None,
        events: EventSink = null_sink,
        odometry_timeout_s: float = 0.6,
        startup_s: float = 2.0,
        max_linear: float = 0.3,
        max_angular: float = 1.0,
        switch_to_navigation: bool = True,
        wait: bool = True,
        node_name: str = "tacnav_link",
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
        self._rclpy, self._types = _import_ros2()
        self._owns_context = not self._rclpy.ok()
        if self._owns_context:
            self._rclpy.init()
        self.navigation_mode: bool | None = None
        self._start_node(node_name)
        try:
            self._switch_requested = switch_to_navigation
            if switch_to_navigation:
                self.switch_to_navigation_mode()
            self._begin()
            if wait:
                self.wait_for_odometry()
        except BaseException:
            self.close()
            raise

    def _start_node(self, node_name: str) -> None:
        """The node, its publishers and subscriptions, spun by an executor in a daemon thread."""
        t = self._types
        node = self._node = self._rclpy.create_node(node_name)
        best_effort = t["QoSProfile"](depth=10, reliability=t["ReliabilityPolicy"].BEST_EFFORT)
        self._cmd = node.create_publisher(t["Twist"], CMD_VEL_TOPIC, 1)
        self._intent = node.create_publisher(t["String"], INTENT_TOPIC, 10)
        self._tactile = node.create_publisher(t["Float32MultiArray"], TACTILE_TOPIC, 5)
        node.create_subscription(t["Odometry"], ODOM_TOPIC, self._on_odometry, best_effort)
        node.create_subscription(t["Bool"], RUNSTOP_TOPIC, lambda m: self._on_runstop(m.data), best_effort)
        self._executor = t["SingleThreadedExecutor"]()
        self._executor.add_node(node)
        self._spinner = threading.Thread(target=self._executor.spin, name="Ros2Link-spin", daemon=True)
        self._spinner.start()

    def _call(self, kind: str, service: str, timeout: float, **request: Any) -> tuple[bool, str]:
        """Call a ``std_srvs`` service; its ``(success, message)``.

        Raises
        ------
        TimeoutError
            If there is no such service or it does not reply within ``timeout`` s.
        """
        client = self._node.create_client(self._types[kind], service)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f"no server for service {service!r} found within {timeout} s")
            done = threading.Event()
            future = client.call_async(self._types[kind].Request(**request))
            future.add_done_callback(lambda _: done.set())
            if not done.wait(timeout) or future.result() is None:
                raise TimeoutError(f"service {service!r} did not reply within {timeout} s")
            return bool(future.result().success), str(future.result().message)
        finally:
            self._node.destroy_client(client)

    def switch_to_navigation_mode(self, timeout: float = 2.0) -> bool:
        """Call ``/switch_to_navigation_mode``; True if the driver switched (failures are logged)."""
        try:
            success, _ = self._call("Trigger", NAVIGATION_SERVICE, timeout)
        except TimeoutError as exc:
            log.warning("%s; run on the robot: %s", exc, NAVIGATION_COMMAND)
            success = False
        self.navigation_mode = success
        return success

    def request_runstop(self, pressed: bool = True, timeout: float = 1.0) -> tuple[bool, str]:
        """Call the robot's ``/runstop`` (``std_srvs/srv/SetBool``); ``(success, message)``, never raises."""
        try:
            return self._call("SetBool", RUNSTOP_SERVICE, timeout, data=pressed)
        except TimeoutError as exc:
            return False, str(exc)

    def hint(self) -> str:
        mode = {None: "not requested", True: "switched", False: "NOT confirmed"}[self.navigation_mode]
        return (
            "check that stretch_driver is running (ros2 launch stretch_core stretch_driver.launch.py) and "
            f"`ros2 topic hz {ODOM_TOPIC}` shows about 30 Hz in this shell's ROS_DOMAIN_ID; "
            f"navigation mode {mode} ({NAVIGATION_COMMAND})"
        )

    def _on_odometry(self, m: Any) -> None:
        stamp_ns = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec  # kept as the robot sent it
        p, q = m.pose.pose.position, m.pose.pose.orientation
        self.monitor.accept(
            stamp_ns * 1e-9, p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w), m.twist.twist.linear.x,
            m.twist.twist.angular.z, stamp_ns=stamp_ns,
        )

    def _write_twist(self, velocity: Velocity) -> None:
        twist = self._types["Twist"]()
        twist.linear.x, twist.angular.z = float(velocity.linear), float(velocity.angular)
        self._cmd.publish(twist)

    def _write_intent(self, intent: Intent) -> None:
        self._intent.publish(self._types["String"](data=Intent(intent).value))

    def _write_tactile(self, frame: TactileFrame) -> None:
        rows, cols = frame.taxels.shape
        m = self._types["Float32MultiArray"]()
        dim = self._types["MultiArrayDimension"]
        m.layout.dim = [dim(label="rows", size=rows, stride=rows * cols), dim(label="cols", size=cols, stride=cols)]
        m.data = [float(v) for v in frame.taxels.ravel()]
        self._tactile.publish(m)

    def _release(self) -> None:
        if hasattr(self, "_executor"):
            self._executor.shutdown()
        if hasattr(self, "_node"):
            self._node.destroy_node()
        if self._owns_context and self._rclpy.ok():
            self._rclpy.shutdown()
