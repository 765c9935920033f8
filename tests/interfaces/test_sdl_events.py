"""get_events survives pygame's stale joystick-removal bug."""

from __future__ import annotations

import pytest

pygame = pytest.importorskip("pygame")

from interfaces.sdl_events import get_events  # noqa: E402
from interfaces.sdl_virtual import VirtualJoystick  # noqa: E402


def _stale_removal_queued() -> None:
    """Queue a JOYDEVICEREMOVED that pygame's own event.get cannot convert."""
    with VirtualJoystick(n_axes=2) as first:
        pygame.event.pump()
        pygame.joystick.Joystick(0)
        first.detach()
        pygame.event.get(pygame.JOYDEVICEREMOVED)  # leaves the ADDED events unconverted
    with VirtualJoystick(n_axes=2):
        pass
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_SPACE, mod=0, unicode=" "))


def test_pygame_itself_fails_on_the_stale_event() -> None:
    _stale_removal_queued()
    with pytest.raises(SystemError):
        for _ in range(8):  # the bad event is somewhere in the queue
            pygame.event.get()
    get_events()


def test_get_events_returns_the_rest_of_the_queue() -> None:
    _stale_removal_queued()
    events = get_events()
    keys = [e.key for e in events if e.type == pygame.KEYDOWN]
    assert keys == [pygame.K_SPACE]
    assert get_events() == []
