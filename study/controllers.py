"""The controllers a condition can name (``[conditions.<name>].controller``), by their fixed names.

Shaped like the robot links' :data:`interfaces.stretch.LINKS`: one
:class:`ControllerKind` per name in :data:`CONTROLLERS` says which config
dataclass reads the condition's table and which builders make a trial's parts,
live (``study.live_env``) and simulated (``study.sim_env``, the dry run's
simulated participant). The protocol, both environments and the dry run look a
kind up here with :func:`controller_kind`; none of them has a branch per kind.

To add an interface (say head tracking): write its controller and config
dataclass under ``interfaces/`` (``from_mapping(table)`` reads the condition's
table), its builders in ``study/devices.py`` (a live one and a simulated one,
the simulated one with an actor in ``study/sim/actors.py`` that drives it like
a participant), and add one entry below (with the devices its live trial
reads, so the session's preflight checks them).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from study import devices
from study.devices import LiveDevices, SimRequest, TrialParts, TrialRequest
from study.errors import ProtocolError

__all__ = ["CONTROLLERS", "ConfigType", "ControllerKind", "controller_kind"]


class ConfigType(Protocol):
    """A controller's config dataclass: reads a ``[conditions.<name>]`` table."""

    def from_mapping(self, table: Mapping[str, Any]) -> Any: ...


@dataclass(frozen=True)
class ControllerKind:
    """One controller: its config type and its trial builders.

    Attributes
    ----------
    config : callable
        Returns the config dataclass (imports the device module when called, so
        reading a protocol needs no device library).
    live : callable
        ``live(request, devices) -> TrialParts``: the real device.
    simulated : callable
        ``simulated(request) -> TrialParts``: the real controller driven by the
        simulated participant.
    devices : frozenset of str
        The devices a live trial of this kind reads, among the preflight's
        :data:`~study.preflight.DEVICES` (``"sensor"``, ``"joystick"``,
        ``"microphone"``); the session's preflight checks these before the
        first trial. Empty for a kind that needs none of them.
    """

    config: Callable[[], ConfigType]
    live: Callable[[TrialRequest, LiveDevices], TrialParts]
    simulated: Callable[[SimRequest], TrialParts]
    devices: frozenset[str] = frozenset()


def _tactile_config() -> ConfigType:
    from interfaces.tactile.controller import TactileConfig

    return TactileConfig


def _joystick_config() -> ConfigType:
    from interfaces.joystick import JoystickConfig

    return JoystickConfig


def _voice_config() -> ConfigType:
    from interfaces.voice import VoiceConfig

    return VoiceConfig


CONTROLLERS: dict[str, ControllerKind] = {
    "tactile": ControllerKind(_tactile_config, devices.live_tactile, devices.sim_tactile, frozenset({"sensor"})),
    "joystick": ControllerKind(_joystick_config, devices.live_joystick, devices.sim_joystick, frozenset({"joystick"})),
    "voice": ControllerKind(_voice_config, devices.live_voice, devices.sim_voice, frozenset({"microphone"})),
}
"""The controllers by their fixed names."""


def controller_kind(name: str) -> ControllerKind:
    """The registry entry of controller ``name``.

    Raises
    ------
    ProtocolError
        If no controller has that name.
    """
    kind = CONTROLLERS.get(name)
    if kind is None:
        raise ProtocolError(f"controller {name!r} is unknown; expected one of {sorted(CONTROLLERS)}")
    return kind
