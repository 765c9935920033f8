"""Joystick controller: the paper's mapping, through a real SDL virtual joystick."""

from __future__ import annotations

from pathlib import Path

import pytest

from interfaces.compat import tomllib
from interfaces.errors import JoystickError
from interfaces.events import EventRecorder
from interfaces.joystick import JoystickConfig, JoystickController, axes_to_velocity
from interfaces.types import Controller, Velocity

pygame = pytest.importorskip("pygame")
from interfaces.sdl_virtual import VirtualJoystick  # noqa: E402

PROTOCOL = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"
CFG = JoystickConfig()  # axis 1 forward/back (up negative), axis 0 left/right (left negative)


def test_protocol_section_maps_to_the_config() -> None:
    table = tomllib.loads(PROTOCOL.read_text())["conditions"]["joystick"]
    config = JoystickConfig.from_mapping(table)
    assert config.forward_speed == pytest.approx(0.10)
    assert config.turn_rate == pytest.approx(0.52)
    assert (config.axis_linear, config.axis_angular, config.invert_linear, config.invert_angular) == (1, 0, True, True)


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"dead_zon": 0.1}, r"unknown key 'dead_zon' in the joystick config"),
        ({"dead_zone": 1.0}, r"dead_zone = 1\.0: expected a fraction in 0\.\.1"),
        ({"forward_speed": -0.1}, r"forward_speed = -0\.1: expected a number > 0"),
        ({"axis_linear": "1"}, r"axis_linear = '1': expected an SDL axis number"),
        ({"invert_linear": 1}, r"invert_linear = 1: expected true or false"),
        ({"response": "cubic"}, r"response = 'cubic': expected one of \['proportional', 'fixed'\]"),
        ({"axis_linear": 0}, r"axis_linear = axis_angular = 0: expected two different axes"),
        ({"forward_speed": 0.2}, r"forward_speed = 0\.2: expected at most max_linear = 0\.1"),
        ({"controller": "voice"}, r"controller = 'voice': expected 'joystick'"),
    ],
)
def test_bad_protocol_values_are_named(table: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        JoystickConfig.from_mapping(table)


@pytest.mark.parametrize(
    ("lin_axis", "ang_axis", "expected"),
    [
        (-1.0, 0.0, Velocity(0.10, 0.0)),  # full forward
        (1.0, 0.0, Velocity(0.0, 0.0)),  # backward is disabled
        (0.0, -1.0, Velocity(0.0, 0.52)),  # full left turns left (positive)
        (0.0, 1.0, Velocity(0.0, -0.52)),  # full right
        (-0.19, 0.15, Velocity(0.0, 0.0)),  # inside the 0.2 dead zone
        (-0.6, 0.0, Velocity(0.05, 0.0)),  # (0.6 - 0.2) / 0.8 = half travel -> 0.05 m/s
        (-1.0, -0.6, Velocity(0.10, 0.26)),
    ],
)
def test_axes_to_velocity_proportional(lin_axis: float, ang_axis: float, expected: Velocity) -> None:
    got = axes_to_velocity(lin_axis, ang_axis, CFG)
    assert got.linear == pytest.approx(expected.linear)
    assert got.angular == pytest.approx(expected.angular)


def test_axes_to_velocity_fixed_and_signs() -> None:
    fixed = JoystickConfig(response="fixed")
    assert axes_to_velocity(-0.3, 0.3, fixed) == Velocity(0.10, -0.52)
    plain = JoystickConfig(invert_linear=False, invert_angular=False)
    assert axes_to_velocity(1.0, 1.0, plain) == Velocity(0.10, 0.52)
    assert axes_to_velocity(float("nan"), 0.0, CFG) == Velocity.ZERO


def _poll(controller: JoystickController, stick: VirtualJoystick, lin: float, ang: float, now: float) -> Velocity:
    stick.set_axis(CFG.axis_linear, lin)
    stick.set_axis(CFG.axis_angular, ang)
    return controller.poll(now)


def test_velocity_sequence_through_pygame_polling() -> None:
    events = EventRecorder()
    with VirtualJoystick(n_axes=2, n_buttons=4) as stick:
        controller = JoystickController(CFG, events=events)
        assert isinstance(controller, Controller)
        assert controller.poll(0.0) == Velocity.ZERO  # before start
        controller.start()
        assert "Virtual" in controller.name
        script = [(0.0, 0.0), (-1.0, 0.0), (-1.0, -1.0), (0.0, 1.0), (1.0, 0.0), (0.1, -0.1), (-0.6, 0.0)]
        got = [_poll(controller, stick, lin, ang, 0.05 * i) for i, (lin, ang) in enumerate(script)]
        controller.stop()
        assert controller.poll(1.0) == Velocity.ZERO
    expected = [(0, 0), (0.10, 0), (0.10, 0.52), (0, -0.52), (0, 0), (0, 0), (0.05, 0)]
    assert [(round(v.linear, 3), round(v.angular, 3)) for v in got] == [(float(a), float(b)) for a, b in expected]
    axes = [e["axes"] for e in events.of_kind("input")]
    assert axes[0] == [0.0, 0.0] and axes[1] == [-1.0, 0.0] and len(axes) == len(script)


@pytest.mark.parametrize("steal_events", [False, True])
def test_unplugging_stops_at_once_and_is_logged(steal_events: bool) -> None:
    events = EventRecorder()
    stick = VirtualJoystick(n_axes=2, n_buttons=0)
    controller = JoystickController(CFG, events=events)
    try:
        controller.start()
        assert _poll(controller, stick, -1.0, 0.0, 0.0) == Velocity(0.10, 0.0)
        stick.detach()
        if steal_events:  # another part of the program emptied SDL's queue
            pygame.event.get()
        assert controller.poll(0.05) == Velocity.ZERO
        assert controller.poll(0.10) == Velocity.ZERO
        assert not controller.connected
        faults = events.of_kind("fault")
        assert faults == [{"reason": "joystick_removed", "detail": controller.name}]

        # Plugged back in with the stick still pushed: nothing until it is centred.
        with VirtualJoystick(n_axes=2, n_buttons=0) as again:
            again.set_axis(CFG.axis_linear, -1.0)
            assert controller.poll(0.15) == Velocity.ZERO
            assert events.of_kind("fault")[-1]["reason"] == "joystick_reconnected"
            assert _poll(controller, again, -1.0, 0.0, 0.20) == Velocity.ZERO
            assert _poll(controller, again, 0.0, 0.0, 0.25) == Velocity.ZERO
            assert _poll(controller, again, -1.0, 0.0, 0.30) == Velocity(0.10, 0.0)
    finally:
        controller.stop()
        stick.detach()


def test_no_joystick_is_a_clear_error() -> None:
    pygame.display.init()
    pygame.joystick.init()
    pygame.event.pump()
    assert pygame.joystick.get_count() == 0, "another test left a joystick attached"
    with pytest.raises(JoystickError, match="no joystick found: SDL sees 0 joysticks"):
        JoystickController(CFG).start()


def test_wrong_device_name_lists_what_was_found() -> None:
    with VirtualJoystick(n_axes=2, n_buttons=0):
        config = JoystickConfig(device="Logitech")
        with pytest.raises(
            JoystickError, match=r"no joystick matches device = 'Logitech'; found 0: 'Virtual Controller'"
        ):
            JoystickController(config).start()
        with pytest.raises(JoystickError, match=r"has 2 axes; the protocol uses axis 3"):
            JoystickController(JoystickConfig(axis_linear=3)).start()
