"""get_events survives pygame's stale joystick-removal bug."""

from __future__ import annotations

import pytest

pygame = pytest.importorskip("pygame")

from interfaces.sdl_events import get_events  # noqa: E402
from interfaces.sdl_virtual import VirtualJoystick  # noqa: E402


def _stale_removal_queued() -> None:
    """Queue a JOYDEVICEREMOVED that pygame's own event.get cannot convert."""
    if not pygame.display.get_init():
        pygame.display.init()
    get_events()  # start from an empty queue, whatever earlier tests left
    with VirtualJoystick(n_axes=2) as first:
        pygame.event.pump()
        pygame.joystick.Joystick(0)
        first.detach()
        get_events(pygame.JOYDEVICEREMOVED)  # leaves the ADDED event unconverted
    with VirtualJoystick(n_axes=2):
        pass
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_SPACE, mod=0, unicode=" "))


def test_get_events_returns_the_rest_of_the_queue() -> None:
    # Run alone, plain pygame.event.get() raises SystemError on this queue and
    # drops the key press (how far the bug shows depends on earlier joysticks).
    _stale_removal_queued()
    events = get_events()
    keys = [e.key for e in events if e.type == pygame.KEYDOWN]
    assert keys == [pygame.K_SPACE]
    assert get_events() == []
