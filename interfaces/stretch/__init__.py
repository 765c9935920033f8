"""Robot links to the Stretch 3 base: simulated (``sim``), ROS 2 over DDS (``dds``), rclpy (``ros2``).

Every link implements :class:`interfaces.types.RobotLink` and sends through one
:class:`SafetyGate`. Pick one by its fixed name::

    from interfaces.stretch import open_robot_link
    link = open_robot_link("sim", protocol=protocol, condition="tactile", clock=clock, events=log)

Importing this package imports neither cyclonedds nor rclpy; the links import
them when they are made. See ``docs/robot-links.md`` for how a trial loop
drives each link.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from interfaces.stretch.dds import DdsLink
from interfaces.stretch.kinematics import BaseParams, DiffDriveBase
from interfaces.stretch.room import Rect, Room
from interfaces.stretch.ros2 import Ros2Link
from interfaces.stretch.safety import SafetyGate, SafetyLimits
from interfaces.stretch.sim import SimLink

__all__ = [
    "LINKS",
    "BaseParams",
    "DdsLink",
    "DiffDriveBase",
    "Rect",
    "Room",
    "Ros2Link",
    "SafetyGate",
    "SafetyLimits",
    "SimLink",
    "link_options",
    "open_robot_link",
]

LINKS: dict[str, type] = {"sim": SimLink, "dds": DdsLink, "ros2": Ros2Link}
"""The robot links by their fixed names."""


def link_options(name: str, protocol: Mapping[str, Any], condition: str) -> dict[str, Any]:
    """Constructor arguments of link ``name`` taken from a parsed protocol.

    ``limits`` from ``[safety]`` and ``[conditions.<condition>]``; for ``sim``
    the room (``[room]``, ``[robot]``) and base parameters (``[robot]``); for
    ``dds`` / ``ros2`` the odometry timeouts (``[safety]``) and the base's top
    speeds (``[robot]``).
    """
    _check_name(name)
    options: dict[str, Any] = {"limits": SafetyLimits.from_mapping(protocol, condition)}
    params = BaseParams.from_mapping(protocol)
    if name == "sim":
        options["params"] = params
        if "room" in protocol:
            options["room"] = Room.from_mapping(protocol)
    else:
        safety = protocol.get("safety", {})
        options["odometry_timeout_s"] = float(safety.get("odometry_timeout_s", 0.6))
        options["startup_s"] = float(safety.get("odometry_startup_s", 2.0))
        options["max_linear"] = params.max_linear
        options["max_angular"] = params.max_angular
    return options


def open_robot_link(
    name: str, *, protocol: Mapping[str, Any] | None = None, condition: str | None = None, **kwargs: Any
) -> Any:
    """Make the robot link called ``name`` (``"sim"``, ``"dds"`` or ``"ros2"``).

    Parameters
    ----------
    name : str
        A key of :data:`LINKS`.
    protocol : mapping, optional
        A parsed protocol; with ``condition``, fills the arguments from it
        (see :func:`link_options`). Explicit ``kwargs`` win.
    condition : str, optional
        The condition whose limits the safety gate enforces.
    **kwargs
        Passed to the link's constructor (``limits=`` is required without a protocol).

    Raises
    ------
    ValueError
        For an unknown name, or a protocol without the condition.
    """
    _check_name(name)
    if protocol is not None:
        if condition is None:
            raise ValueError("open_robot_link(protocol=...) also needs condition=, e.g. 'tactile'")
        kwargs = {**link_options(name, protocol, condition), **kwargs}
    return LINKS[name](**kwargs)


def _check_name(name: str) -> None:
    if name not in LINKS:
        raise ValueError(f"robot link {name!r} is unknown; expected one of {sorted(LINKS)}")
