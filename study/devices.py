"""The joystick and voice controllers for a condition, simulated or live.

Simulated (the demo): the real :class:`~interfaces.joystick.JoystickController`
reads an SDL virtual joystick (:class:`~interfaces.sdl_virtual.VirtualJoystick`)
through pygame, headless with ``SDL_VIDEODRIVER=dummy``; the simulated
participant moves its axes. The real voice controller gets the participant's
words as text through its command handler (no audio in the demo).

Live: the first joystick SDL sees (or ``device`` in the protocol), and the
microphone through SpeechRecognition with the protocol's engine.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable
from typing import Any

from interfaces.clock import Clock

__all__ = ["live_joystick", "live_voice", "make_sim_joystick", "make_sim_voice"]

log = logging.getLogger(__name__)


def make_sim_joystick(protocol: Any, condition: str, clock: Clock, sink: Any, *,
                      headless: bool = True) -> tuple[Any, Any, Callable[[], None]]:
    """(controller, virtual stick, cleanup) for a simulated joystick condition.

    ``headless``: SDL's dummy video driver unless one is chosen (the demo opens
    no window); a dry run with the real screens passes False.
    """
    if headless:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")  # read when SDL starts its joysticks
    from interfaces.joystick import JoystickController
    from interfaces.sdl_virtual import VirtualJoystick

    config = protocol.controller_config(condition)
    n_axes = max(config.axis_linear, config.axis_angular) + 1
    stick = VirtualJoystick(n_axes=max(2, n_axes), n_buttons=2)
    config = dataclasses.replace(config, device=stick.device_index)
    controller = JoystickController(config, events=sink)
    return controller, stick, stick.detach


def live_joystick(protocol: Any, condition: str, clock: Clock, sink: Any) -> Any:
    """The real joystick controller (the protocol's device, or SDL's first joystick)."""
    from interfaces.joystick import JoystickController

    return JoystickController(protocol.controller_config(condition), events=sink)


def make_sim_voice(protocol: Any, condition: str, clock: Clock, sink: Any, link: Any) -> tuple[Any, Callable[[str], None]]:
    """(controller, say) for a simulated voice condition: ``say(text)`` is what the participant said."""
    from interfaces.voice import VoiceController

    config = protocol.controller_config(condition)
    controller = VoiceController(config, events=sink, odometry=link.latest_odometry, clock=clock)

    def say(text: str) -> None:
        controller.handle_text(text, clock.now())

    return controller, say


def live_voice(protocol: Any, condition: str, clock: Clock, sink: Any, link: Any, *, enrolment: Any = None) -> Any:
    """The voice controller listening to the microphone (with the participant's enrolment, if any)."""
    from interfaces.voice import VoiceController

    config = protocol.controller_config(condition)
    return VoiceController(config, events=sink, odometry=link.latest_odometry, clock=clock, microphone=True,
                           enrolment=enrolment)
