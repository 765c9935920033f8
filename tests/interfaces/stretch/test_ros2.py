"""The rclpy link: only where rclpy imports (it cannot be installed in CI)."""

from __future__ import annotations

import importlib.util

import numpy as np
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


# -- the thin rclpy layer against a stand-in rclpy -----------------------------
# rclpy cannot be installed here, so these tests replace it (and the message
# packages) with a minimal fake that records what the link does. They check the
# wiring: names, QoS depth, message fields, callbacks; the shared logic behind
# it is tested for real with the dds link.

import sys  # noqa: E402
import threading  # noqa: E402
import types  # noqa: E402
from types import SimpleNamespace as NS  # noqa: E402

from interfaces.types import Intent, TactileFrame, Velocity  # noqa: E402


class _Msg(NS):
    def __init__(self, **kw: object) -> None:
        super().__init__(**kw)


def _twist() -> _Msg:
    return _Msg(linear=_Msg(x=0.0, y=0.0, z=0.0), angular=_Msg(x=0.0, y=0.0, z=0.0))


class _Node:
    def __init__(self, name: str) -> None:
        self.name, self.pubs, self.subs, self.destroyed = name, {}, {}, False

    def create_publisher(self, kind: type, topic: str, qos: object) -> list:
        self.pubs[topic] = []
        return NS(publish=self.pubs[topic].append)

    def create_subscription(self, kind: type, topic: str, callback, qos: object) -> None:  # noqa: ANN001
        self.subs[topic] = callback

    def create_client(self, kind: type, name: str) -> NS:
        self.service = name

        def call_async(request: object) -> NS:
            self.request = request
            return NS(add_done_callback=lambda fn: fn(None), result=lambda: NS(success=True, message="ok"))

        return NS(wait_for_service=lambda timeout_sec: True, call_async=call_async)

    def destroy_client(self, client: object) -> None:
        pass

    def destroy_node(self) -> None:
        self.destroyed = True


@pytest.fixture
def fake_rclpy(monkeypatch: pytest.MonkeyPatch) -> NS:
    state = NS(ok=False, nodes=[])
    stop = threading.Event()

    def create_node(name: str) -> _Node:
        state.nodes.append(_Node(name))
        return state.nodes[-1]

    rclpy = types.ModuleType("rclpy")
    rclpy.ok = lambda: state.ok
    rclpy.init = lambda: setattr(state, "ok", True)
    rclpy.shutdown = lambda: setattr(state, "ok", False)
    rclpy.create_node = create_node
    executors = types.ModuleType("rclpy.executors")
    executors.SingleThreadedExecutor = lambda: NS(add_node=lambda n: None, spin=stop.wait, shutdown=stop.set)
    qos = types.ModuleType("rclpy.qos")
    qos.QoSProfile = lambda **kw: NS(**kw)
    qos.ReliabilityPolicy = NS(BEST_EFFORT="best_effort")
    modules = {
        "rclpy": rclpy,
        "rclpy.executors": executors,
        "rclpy.qos": qos,
        "geometry_msgs.msg": NS(Twist=_twist),
        "nav_msgs.msg": NS(Odometry=object),
        "std_msgs.msg": NS(
            Bool=object,
            String=_Msg,
            Float32MultiArray=lambda: _Msg(layout=_Msg(dim=[]), data=[]),
            MultiArrayDimension=_Msg,
        ),
        "std_srvs.srv": NS(Trigger=NS(Request=lambda: NS()), SetBool=NS(Request=lambda **kw: NS(**kw))),
    }
    for name in ("geometry_msgs", "nav_msgs", "std_msgs", "std_srvs"):
        modules[name] = types.ModuleType(name)
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    return state


def _odometry(stamp: float, x: float) -> NS:
    return NS(
        header=NS(stamp=NS(sec=int(stamp), nanosec=int((stamp % 1) * 1e9))),
        pose=NS(pose=NS(position=NS(x=x, y=0.0), orientation=NS(x=0.0, y=0.0, z=0.0, w=1.0))),
        twist=NS(twist=NS(linear=NS(x=0.1), angular=NS(z=0.0))),
    )


@pytest.mark.skipif(HAS_RCLPY, reason="the real rclpy is installed here")
def test_ros2_link_wiring_with_a_stand_in_rclpy(fake_rclpy: NS) -> None:
    from interfaces.stretch.ros2 import Ros2Link

    link = Ros2Link(SafetyLimits(0.1, 0.5), wait=False)
    node = fake_rclpy.nodes[0]
    assert fake_rclpy.ok and node.name == "tacnav_link"
    assert link.navigation_mode is True and node.service == "/switch_to_navigation_mode"
    assert sorted(node.pubs) == ["/stretch/cmd_vel", "/tacnav/intent", "/tacnav/tactile"]
    assert sorted(node.subs) == ["/is_runstopped", "/odom"]

    node.subs["/odom"](_odometry(10.0, 0.0))
    assert link.wait_for_odometry(1.0).x == 0.0
    link.send(Velocity(0.1, -0.4))
    twist = node.pubs["/stretch/cmd_vel"][-1]
    assert twist.angular.z == -0.4 and 0.0 <= twist.linear.x <= 0.1

    link.publish_intent(Intent.SPEED_UP)
    assert node.pubs["/tacnav/intent"][-1].data == "speed_up"
    link.publish_tactile(TactileFrame(0.0, np.ones((11, 5)), 0))
    frame = node.pubs["/tacnav/tactile"][-1]
    assert [(d.label, d.size, d.stride) for d in frame.layout.dim] == [("rows", 11, 55), ("cols", 5, 5)]
    assert len(frame.data) == 55

    assert link.request_runstop(True) == (True, "ok")
    assert node.service == "/runstop" and node.request.data is True

    node.subs["/is_runstopped"](NS(data=True))
    assert link.gate.estopped
    link.close()
    last = node.pubs["/stretch/cmd_vel"][-1]
    assert (last.linear.x, last.angular.z) == (0.0, 0.0)
    assert node.destroyed and not fake_rclpy.ok
