"""The SDL virtual joystick, seen through pygame's own joystick module."""

from __future__ import annotations

import pytest

pygame = pytest.importorskip("pygame")

from interfaces.errors import DeviceError  # noqa: E402
from interfaces.sdl_virtual import VirtualJoystick, sdl_library  # noqa: E402


def _pygame_stick(instance_id: int):
    for i in range(pygame.joystick.get_count()):
        stick = pygame.joystick.Joystick(i)
        if stick.get_instance_id() == instance_id:
            return stick
    raise AssertionError(f"pygame does not list joystick instance {instance_id}")


def test_library_is_the_one_pygame_loaded() -> None:
    lib = sdl_library()
    assert "SDL2" in lib._name


def test_attach_set_axes_buttons_and_detach() -> None:
    with VirtualJoystick(n_axes=3, n_buttons=2) as vj:
        pygame.event.pump()
        stick = _pygame_stick(vj.instance_id)
        assert stick.get_numaxes() == 3
        assert stick.get_numbuttons() == 2
        vj.set_axis(1, -1.0)
        vj.set_axis(2, 0.5)
        vj.set_button(1, True)
        pygame.event.pump()
        assert stick.get_axis(1) == pytest.approx(-1.0)
        assert stick.get_axis(2) == pytest.approx(0.5, abs=1e-4)
        assert stick.get_axis(0) == pytest.approx(0.0, abs=1e-4)
        assert stick.get_button(1) == 1
        vj.detach()
        assert not vj.attached
        removed = [e for e in pygame.event.get(pygame.JOYDEVICEREMOVED) if e.instance_id == vj.instance_id]
        assert len(removed) == 1
        vj.detach()  # idempotent
    assert vj.instance_id not in {
        pygame.joystick.Joystick(i).get_instance_id() for i in range(pygame.joystick.get_count())
    }


def test_bad_values_are_refused() -> None:
    with VirtualJoystick(n_axes=2, n_buttons=1) as vj:
        with pytest.raises(ValueError, match=r"axis 2 must be an integer in 0\.\.1"):
            vj.set_axis(2, 0.0)
        with pytest.raises(ValueError, match=r"axis value 1\.5 must be a number in -1\.\.1"):
            vj.set_axis(0, 1.5)
        with pytest.raises(ValueError, match=r"button 3 must be"):
            vj.set_button(3, True)
    with pytest.raises(DeviceError, match="detached: cannot set axis 0"):
        vj.set_axis(0, 0.0)
    with pytest.raises(ValueError, match="n_axes 0 must be"):
        VirtualJoystick(n_axes=0)
