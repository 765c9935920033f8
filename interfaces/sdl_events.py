"""Reading pygame's event queue without losing key presses.

pygame 2.6 converts a ``JOYDEVICEREMOVED`` event for a joystick whose
``JOYDEVICEADDED`` it could not convert (a device attached and removed
between two reads: a loose connector, or a virtual joystick in tests) by
deleting a key its joystick map does not hold. ``pygame.event.get`` then
raises ``SystemError`` from a ``KeyError`` and drops the whole batch it had
taken from SDL's queue, key presses included: an emergency-stop key could be
lost. :func:`get_events` therefore takes the device events in a batch of
their own (on that error only device events are lost, and joystick users
re-check the device list anyway), then everything else without pumping
SDL again, so no new device event can enter the second batch. Every place
that reads pygame events goes through it.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

__all__ = ["get_events"]

log = logging.getLogger(__name__)

_MAX_RETRIES = 8


def get_events(types: int | Sequence[int] | None = None) -> list[Any]:
    """Return and remove the queued pygame events (of ``types``, if given).

    Parameters
    ----------
    types : int or sequence of int, optional
        pygame event types to take; all events when None.

    Returns
    -------
    list of pygame.event.Event
        Joystick device events first (minus any that pygame could not
        convert, logged at debug level), then the other events in queue order.
    """
    import pygame

    device_types = [pygame.JOYDEVICEADDED, pygame.JOYDEVICEREMOVED]
    wanted = None if types is None else ({types} if isinstance(types, int) else set(types))
    device: list[Any] = []
    for _ in range(_MAX_RETRIES):
        try:
            device.extend(pygame.event.get(device_types))  # pumps SDL once
            break
        except SystemError as exc:
            if not isinstance(exc.__cause__ or exc.__context__, KeyError):
                raise
            log.debug("pygame dropped a joystick device event it could not convert: %s", exc)
    if wanted is None:
        rest = pygame.event.get(pump=False, exclude=device_types)
    else:
        other = [t for t in wanted if t not in device_types]
        rest = pygame.event.get(other, pump=False) if other else []
    return [e for e in device if wanted is None or e.type in wanted] + rest
