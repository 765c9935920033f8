"""Each controller's builders: the parts of one trial, simulated or live (the registry is ``study.controllers``).

Simulated (the demo, dry runs): the real controller behind a simulated
participant. Tactile: the real decoder, output filter and controller fed by
the participant's simulated grip (:class:`~study.sim.actors.TactileActor`,
also the trial's frame feed). Joystick: the real
:class:`~interfaces.joystick.JoystickController` reads an SDL virtual joystick
(:class:`~interfaces.sdl_virtual.VirtualJoystick`) through pygame, headless
with ``SDL_VIDEODRIVER=dummy``; the participant moves its axes. Voice: the
real voice controller gets the participant's words as text through its
command handler (no audio).

Live: the tactile sensor read by a thread (what the live environment lends as
:class:`LiveDevices`), the first joystick SDL sees (or ``device`` in the
protocol), and the microphone through SpeechRecognition with the protocol's
engine and the participant's enrolment.

A builder takes a :class:`TrialRequest` (a :class:`SimRequest` when
simulated) and returns :class:`TrialParts`; it never opens the robot link or
the console (the environment does, for every controller alike).
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from interfaces.clock import Clock
from interfaces.events import EventSink
from interfaces.types import Controller, RobotLink
from study.live import LiveView
from study.sim.actors import ActingParticipant, JoystickActor, TactileActor, VoiceActor
from study.trial import FrameFeed, TrialActor

__all__ = [
    "LiveDevices",
    "SimRequest",
    "TrainedCalibration",
    "TrialParts",
    "TrialRequest",
    "live_joystick",
    "live_tactile",
    "live_voice",
    "sim_joystick",
    "sim_tactile",
    "sim_voice",
]

log = logging.getLogger(__name__)


@dataclass
class TrialParts:
    """What a builder makes for one trial (the environment adds the console)."""

    controller: Controller
    link: RobotLink
    feed: FrameFeed | None = None
    actor: TrialActor | None = None
    console: LiveView | None = None
    cleanup: Callable[[], None] | None = None


class TrainedCalibration(Protocol):
    """What a trial reads of the participant's calibration (:class:`study.calibration.CalibrationResult`)."""

    @property
    def model(self) -> Any:
        """The trained classifier."""
        ...

    @property
    def report(self) -> dict[str, Any]:
        """The calibration report (``grip_threshold`` among its keys)."""
        ...

    @property
    def paths(self) -> dict[str, Path]:
        """The calibration's files (``report``, ``model``, ``voice_enrolment``, ...)."""
        ...


@dataclass(frozen=True)
class TrialRequest:
    """What every builder gets for one trial.

    Attributes
    ----------
    protocol : study.protocol.Protocol
        Typed ``Any`` here: the protocol reads its config types from the
        registry, which imports this module.
    condition : str
        The condition's name (``[conditions.<name>]``).
    clock : Clock
        The trial's clock.
    link : RobotLink
        The trial's robot link (already open).
    sink : EventSink
        The trial's event log.
    calibration : TrainedCalibration
    """

    protocol: Any
    condition: str
    clock: Clock
    link: RobotLink
    sink: EventSink
    calibration: TrainedCalibration

    @property
    def config(self) -> Any:
        """The condition's controller config (``XConfig.from_mapping`` of its table)."""
        return self.protocol.controller_config(self.condition)

    @property
    def table(self) -> Mapping[str, Any]:
        """The ``[conditions.<name>]`` table."""
        table: Mapping[str, Any] = self.protocol.condition(self.condition)
        return table


@dataclass(frozen=True, kw_only=True)
class SimRequest(TrialRequest):
    """A simulated trial: also the participant who acts.

    Attributes
    ----------
    participant : ActingParticipant
    unplug : (float, float) or None
        The tactile sensor is unplugged between these trial times, s.
    headless : bool
        SDL's dummy video driver unless one is chosen (a dry run with the real
        screens passes False).
    """

    participant: ActingParticipant
    unplug: tuple[float, float] | None = None
    headless: bool = True


class LiveDevices(Protocol):
    """What the live environment lends a live builder (``study.live_env.LiveEnvironment``)."""

    def tactile_feed(self, calibration: TrainedCalibration) -> FrameFeed:
        """The tactile sensor, read without blocking the trial loop."""
        ...

    def voice_enrolment(self, condition: str, calibration: TrainedCalibration, sink: EventSink) -> Any:
        """The participant's voice enrolment (saved or recorded now), or None."""
        ...


# -- tactile -------------------------------------------------------------------------------


def _tactile_controller(request: TrialRequest) -> Any:
    from interfaces.tactile.controller import TactileController

    calibration = request.calibration
    return TactileController(request.config, calibration.model, events=request.sink,
                             grip_threshold=calibration.report.get("grip_threshold"))


def sim_tactile(request: SimRequest) -> TrialParts:
    """The tactile controller fed by the participant's simulated grip (the actor is the frame feed)."""
    controller = _tactile_controller(request)
    actor = TactileActor(request.participant, request.protocol, request.clock.now(), float(request.table["max_linear"]))
    actor.unplugged = request.unplug
    return TrialParts(controller, request.link, feed=actor, actor=actor)


def live_tactile(request: TrialRequest, devices: LiveDevices) -> TrialParts:
    """The tactile controller fed by the sensor (closed when the trial ends)."""
    controller = _tactile_controller(request)
    feed = devices.tactile_feed(request.calibration)
    return TrialParts(controller, request.link, feed=feed, cleanup=feed.close)


# -- joystick ------------------------------------------------------------------------------


def sim_joystick(request: SimRequest) -> TrialParts:
    """The joystick controller reading an SDL virtual stick that the participant moves."""
    if request.headless:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")  # read when SDL starts its joysticks
    from interfaces.joystick import JoystickController
    from interfaces.sdl_virtual import VirtualJoystick

    config = request.config
    n_axes = max(config.axis_linear, config.axis_angular) + 1
    stick = VirtualJoystick(n_axes=max(2, n_axes), n_buttons=2)
    controller = JoystickController(dataclasses.replace(config, device=stick.device_index), events=request.sink)
    actor = JoystickActor(request.participant, request.protocol, stick, request.table)
    return TrialParts(controller, request.link, actor=actor, cleanup=stick.detach)


def live_joystick(request: TrialRequest, devices: LiveDevices) -> TrialParts:
    """The real joystick controller (the protocol's device, or SDL's first joystick)."""
    from interfaces.joystick import JoystickController

    return TrialParts(JoystickController(request.config, events=request.sink), request.link)


# -- voice ---------------------------------------------------------------------------------


def sim_voice(request: SimRequest) -> TrialParts:
    """The voice controller hearing the participant's words as text (no microphone, no recogniser)."""
    from interfaces.voice import VoiceController

    clock = request.clock
    controller = VoiceController(request.config, events=request.sink, odometry=request.link.latest_odometry,
                                 clock=clock)

    def say(text: str) -> None:
        controller.handle_text(text, clock.now())

    actor = VoiceActor(request.participant, request.protocol, say, float(request.table["max_linear"]))
    return TrialParts(controller, request.link, actor=actor)


def live_voice(request: TrialRequest, devices: LiveDevices) -> TrialParts:
    """The voice controller listening to the microphone, with the participant's enrolment if any."""
    from interfaces.voice import VoiceController

    enrolment = devices.voice_enrolment(request.condition, request.calibration, request.sink)
    controller = VoiceController(request.config, events=request.sink, odometry=request.link.latest_odometry,
                                 clock=request.clock, microphone=True, enrolment=enrolment)
    return TrialParts(controller, request.link)
