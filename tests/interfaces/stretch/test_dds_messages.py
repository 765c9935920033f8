"""Our IDL types against rosbags' independent ROS 2 CDR serializer, both ways."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="the dds link needs cyclonedds")

from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from interfaces.stretch import dds_messages as msg  # noqa: E402
from interfaces.stretch.dds import tactile_message  # noqa: E402


@pytest.fixture(scope="module")
def store():  # noqa: ANN201
    return get_typestore(Stores.ROS2_HUMBLE)


def wire(sample: object) -> bytes:
    """The bytes our DataWriter puts on the wire (plain CDR, XCDR1)."""
    return sample.serialize(use_version_2=False)  # type: ignore[attr-defined]


def test_type_names_are_the_ros2_dds_names() -> None:
    assert msg.Twist.__idl_typename__ == "geometry_msgs::msg::dds_::Twist_"
    assert msg.Odometry.__idl_typename__ == "nav_msgs::msg::dds_::Odometry_"
    assert msg.String.__idl_typename__ == "std_msgs::msg::dds_::String_"
    assert msg.Float32MultiArray.__idl_typename__ == "std_msgs::msg::dds_::Float32MultiArray_"
    assert msg.TriggerRequest.__idl_typename__ == "std_srvs::srv::dds_::Trigger_Request_"
    assert msg.TriggerResponse.__idl_typename__ == "std_srvs::srv::dds_::Trigger_Response_"


def test_twist_both_ways(store) -> None:  # noqa: ANN001
    ours = msg.Twist(msg.Vector3(0.1, 0.0, 0.0), msg.Vector3(0.0, 0.0, -0.52))
    data = wire(ours)
    assert data[:4] == b"\x00\x01\x00\x00"  # CDR little endian, as ROS 2 writes
    theirs = store.deserialize_cdr(data, "geometry_msgs/msg/Twist")
    assert (theirs.linear.x, theirs.angular.z) == (0.1, -0.52)
    assert store.serialize_cdr(theirs, "geometry_msgs/msg/Twist") == data
    assert msg.Twist.deserialize(store.serialize_cdr(theirs, "geometry_msgs/msg/Twist")) == ours


def test_odometry_both_ways(store) -> None:  # noqa: ANN001
    Time, Header = store.types["builtin_interfaces/msg/Time"], store.types["std_msgs/msg/Header"]
    Odometry = store.types["nav_msgs/msg/Odometry"]
    Pwc, Pose = store.types["geometry_msgs/msg/PoseWithCovariance"], store.types["geometry_msgs/msg/Pose"]
    Point, Quat = store.types["geometry_msgs/msg/Point"], store.types["geometry_msgs/msg/Quaternion"]
    Twc, Twist = store.types["geometry_msgs/msg/TwistWithCovariance"], store.types["geometry_msgs/msg/Twist"]
    V3 = store.types["geometry_msgs/msg/Vector3"]
    cov = np.arange(36, dtype=np.float64)
    theirs = Odometry(
        header=Header(stamp=Time(sec=1700000000, nanosec=123456789), frame_id="odom"),
        child_frame_id="base_link",
        pose=Pwc(
            pose=Pose(position=Point(x=1.5, y=-0.25, z=0.0), orientation=Quat(x=0.0, y=0.0, z=0.6, w=0.8)),
            covariance=cov,
        ),
        twist=Twc(twist=Twist(linear=V3(x=0.1, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.3)), covariance=cov * 2),
    )
    data = store.serialize_cdr(theirs, "nav_msgs/msg/Odometry")
    ours = msg.Odometry.deserialize(data)
    assert ours.header.stamp == msg.Time(1700000000, 123456789)
    assert ours.header.frame_id == "odom" and ours.child_frame_id == "base_link"
    assert ours.pose.pose.position == msg.Point(1.5, -0.25, 0.0)
    assert ours.pose.pose.orientation == msg.Quaternion(0.0, 0.0, 0.6, 0.8)
    assert list(ours.pose.covariance) == cov.tolist()
    assert ours.twist.twist.angular.z == 0.3
    assert wire(ours) == data
    back = store.deserialize_cdr(wire(ours), "nav_msgs/msg/Odometry")
    assert back.header.frame_id == "odom" and back.pose.pose.position.y == -0.25
    np.testing.assert_array_equal(back.twist.covariance, cov * 2)


def test_intent_string_both_ways(store) -> None:  # noqa: ANN001
    data = wire(msg.String("turn_left"))
    assert store.deserialize_cdr(data, "std_msgs/msg/String").data == "turn_left"
    String = store.types["std_msgs/msg/String"]
    assert msg.String.deserialize(store.serialize_cdr(String(data="stop"), "std_msgs/msg/String")).data == "stop"


def test_tactile_frame_is_an_11_by_5_float32_multiarray(store) -> None:  # noqa: ANN001
    taxels = np.arange(55, dtype=np.float64).reshape(11, 5) / 10
    data = wire(tactile_message(taxels))
    theirs = store.deserialize_cdr(data, "std_msgs/msg/Float32MultiArray")
    dims = [(d.label, d.size, d.stride) for d in theirs.layout.dim]
    assert dims == [("rows", 11, 55), ("cols", 5, 5)]
    np.testing.assert_array_equal(theirs.data.reshape(11, 5), taxels.astype(np.float32))
    assert store.serialize_cdr(theirs, "std_msgs/msg/Float32MultiArray") == data


def test_trigger_carries_the_rmw_cyclonedds_request_header() -> None:
    # rmw_cyclonedds puts client id (uint64) + sequence number (int64) before the ROS
    # request and reply; rosbags serializes the same layout independently.
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(
        get_types_from_msg(
            "uint64 client_id\nint64 sequence_number\nuint8 structure_needs_at_least_one_member", "t/msg/Req"
        )
        | get_types_from_msg("uint64 client_id\nint64 sequence_number\nbool success\nstring message", "t/msg/Res")
    )
    Req = store.types["t/msg/Req"]
    data = wire(msg.TriggerRequest(client_id=0x0102030405060708, sequence_number=3))
    assert data[4:12] == (0x0102030405060708).to_bytes(8, "little")
    assert data == store.serialize_cdr(
        Req(client_id=0x0102030405060708, sequence_number=3, structure_needs_at_least_one_member=0), "t/msg/Req"
    )
    reply = msg.TriggerResponse(client_id=9, sequence_number=3, success=True, message="Now in navigation mode.")
    theirs = store.deserialize_cdr(wire(reply), "t/msg/Res")
    assert (theirs.client_id, theirs.sequence_number, theirs.success, theirs.message) == (
        9, 3, True, "Now in navigation mode."
    )
    assert msg.TriggerResponse.deserialize(store.serialize_cdr(theirs, "t/msg/Res")) == reply


def test_setbool_carries_the_rmw_cyclonedds_request_header() -> None:
    """``/runstop``'s std_srvs/srv/SetBool, checked against rosbags' serializer like Trigger."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(
        get_types_from_msg("uint64 client_id\nint64 sequence_number\nbool data", "s/msg/Req")
        | get_types_from_msg("uint64 client_id\nint64 sequence_number\nbool success\nstring message", "s/msg/Res")
    )
    assert msg.SetBoolRequest.__idl_typename__ == "std_srvs::srv::dds_::SetBool_Request_"
    assert msg.SetBoolResponse.__idl_typename__ == "std_srvs::srv::dds_::SetBool_Response_"
    Req = store.types["s/msg/Req"]
    assert wire(msg.SetBoolRequest(client_id=7, sequence_number=2, data=True)) == store.serialize_cdr(
        Req(client_id=7, sequence_number=2, data=True), "s/msg/Req")
    reply = msg.SetBoolResponse(client_id=7, sequence_number=2, success=True, message="is_runstopped: True")
    theirs = store.deserialize_cdr(wire(reply), "s/msg/Res")
    assert (theirs.success, theirs.message) == (True, "is_runstopped: True")
