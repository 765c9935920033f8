"""The joystick controller of the pilot study (pygame / SDL).

The paper's mapping (Section V-B): pushing forward drives at 0.1 m/s, left and
right turn at about 30 deg/s (0.52 rad/s), pushing backward is disabled and
releasing the stick stops the robot. Axis numbers, signs, speeds and the dead
zone come from ``[conditions.joystick]`` in the protocol file. Any SDL
joystick or game controller works (SDL lists game controllers as joysticks).

Unplugging stops the robot at the next poll and logs a ``fault`` event
(``joystick_removed``): SDL's JOYDEVICEREMOVED is watched, and the device
list is checked too in case another part of the program consumed the event.
A joystick plugged back in is used again only once its stick is centred.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from interfaces.config_table import check_table_keys
from interfaces.errors import JoystickError
from interfaces.events import EventSink, null_sink
from interfaces.sdl_events import get_events
from interfaces.types import Velocity

__all__ = ["RESPONSES", "JoystickConfig", "JoystickController", "axes_to_velocity"]

log = logging.getLogger(__name__)

RESPONSES = ("proportional", "fixed")


@dataclass(frozen=True, slots=True)
class JoystickConfig:
    """Parameters of the joystick condition (``[conditions.joystick]``).

    Attributes
    ----------
    forward_speed : float
        Forward speed at full forward travel, m/s (paper: 0.1).
    turn_rate : float
        Yaw rate at full left or right travel, rad/s (paper: about 0.52).
    axis_linear, axis_angular : int
        SDL axis numbers of the forward/backward and left/right movements.
    invert_linear, invert_angular : bool
        Flip the axis sign first (SDL reports stick-up and stick-left as negative).
    dead_zone : float
        Fraction of full travel (0..1) treated as centred, per axis.
    response : {"proportional", "fixed"}
        ``proportional``: speed grows linearly from 0 at the dead zone's edge to
        the full value at full travel. ``fixed``: the full value as soon as the
        stick leaves the dead zone.
    device : int or str or None
        Which joystick: an SDL device index, a case-insensitive part of its
        name, or None for the first one.
    max_linear, max_angular : float
        The condition's limits, m/s and rad/s (applied by the safety gate;
        the speeds above must not exceed them).
    controller : str
        Always ``"joystick"`` (the protocol's controller key).
    """

    forward_speed: float = 0.10
    turn_rate: float = 0.52
    axis_linear: int = 1
    axis_angular: int = 0
    invert_linear: bool = True
    invert_angular: bool = True
    dead_zone: float = 0.2
    response: str = "proportional"
    device: int | str | None = None
    max_linear: float = 0.10
    max_angular: float = 0.52
    controller: str = "joystick"

    @classmethod
    def from_mapping(cls, d: Mapping[str, Any]) -> JoystickConfig:
        """Build and validate from a ``[conditions.joystick]`` table.

        Missing keys take the defaults.

        Raises
        ------
        ValueError
            Naming the bad key and value and what was expected.
        """
        check_table_keys(d, cls, "joystick config")
        for key, value in d.items():
            if key in ("forward_speed", "turn_rate", "max_linear", "max_angular"):
                positive = isinstance(value, int | float) and math.isfinite(value) and value > 0
                _check(key, value, positive, "a number > 0")
            elif key in ("axis_linear", "axis_angular"):
                _check(key, value, isinstance(value, int) and 0 <= value < 64, "an SDL axis number 0..63")
            elif key in ("invert_linear", "invert_angular"):
                _check(key, value, isinstance(value, bool), "true or false", allow_bool=True)
            elif key == "dead_zone":
                fraction = isinstance(value, int | float) and 0 <= value < 1
                _check(key, value, fraction, "a fraction in 0..1 (excluding 1)")
            elif key == "response":
                _check(key, value, value in RESPONSES, f"one of {list(RESPONSES)}")
            elif key == "device":
                index = isinstance(value, int) and value >= 0
                ok = value is None or index or (isinstance(value, str) and value.strip())
                _check(key, value, bool(ok), "a device index >= 0 or part of the joystick's name")
            elif key == "controller":
                _check(key, value, value == "joystick", "'joystick'")
        values: dict[str, Any] = {k: float(v) if k in _FLOATS else v for k, v in d.items()}  # numbers checked above
        config = cls(**values)
        if config.axis_linear == config.axis_angular:
            raise ValueError(f"axis_linear = axis_angular = {config.axis_linear!r}: expected two different axes")
        if config.forward_speed > config.max_linear:
            raise ValueError(
                f"forward_speed = {config.forward_speed!r}: expected at most max_linear = {config.max_linear!r}")
        if config.turn_rate > config.max_angular:
            raise ValueError(f"turn_rate = {config.turn_rate!r}: expected at most max_angular = {config.max_angular!r}")
        return config


_FLOATS = ("forward_speed", "turn_rate", "max_linear", "max_angular", "dead_zone")


def _check(key: str, value: Any, ok: bool, expected: str, *, allow_bool: bool = False) -> None:
    if not ok or (isinstance(value, bool) and not allow_bool):
        raise ValueError(f"{key} = {value!r}: expected {expected}")


def _shape(a: float, dead_zone: float, response: str) -> float:
    """Axis value after the dead zone, in -1..1 (0 inside the dead zone)."""
    if not math.isfinite(a) or abs(a) <= dead_zone:
        return 0.0
    if response == "fixed":
        return math.copysign(1.0, a)
    return math.copysign(min(1.0, (abs(a) - dead_zone) / (1.0 - dead_zone)), a)


def axes_to_velocity(linear_axis: float, angular_axis: float, config: JoystickConfig) -> Velocity:
    """Map two raw axis values (-1..1, SDL signs) to a base velocity.

    Parameters
    ----------
    linear_axis, angular_axis : float
        Raw readings of ``config.axis_linear`` and ``config.axis_angular``.
    config : JoystickConfig

    Returns
    -------
    Velocity
        Forward speed in 0..forward_speed m/s (backward disabled) and yaw
        rate in -turn_rate..turn_rate rad/s (positive turns left).
    """
    lin = -linear_axis if config.invert_linear else linear_axis
    ang = -angular_axis if config.invert_angular else angular_axis
    forward = max(0.0, _shape(lin, config.dead_zone, config.response))
    turn = _shape(ang, config.dead_zone, config.response)
    return Velocity(forward * config.forward_speed, turn * config.turn_rate)


def _init_pygame() -> Any:
    """Initialise pygame's display (for the event queue) and joystick modules."""
    import pygame

    # Joystick events must arrive even when some window of ours lacks focus.
    os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
    if not pygame.display.get_init():
        try:
            pygame.display.init()
        except pygame.error as exc:
            # A headless robot computer: the event queue works with the dummy driver.
            log.info("no display (%s); using SDL's dummy video driver for joystick events", exc)
            os.environ["SDL_VIDEODRIVER"] = "dummy"
            pygame.display.init()
    pygame.joystick.init()
    return pygame


class JoystickController:
    """Joystick -> velocity, polled by the trial loop (the ``Controller`` protocol).

    Parameters
    ----------
    config : JoystickConfig
    events : EventSink
        Receives ``input`` (``axes``: raw values of the mapped axes, when they
        change by 0.01 or more), and ``fault`` (``joystick_removed``,
        ``joystick_reconnected``).
    """

    def __init__(self, config: JoystickConfig, *, events: EventSink = null_sink) -> None:
        self.config = config
        self.events = events
        self._pg: Any = None
        self._stick: Any = None
        self._instance_id: int | None = None
        self._name = ""
        self._count = 0
        self._removed = False
        self._last_axes: tuple[float, float] | None = None
        self._rearmed = True  # False after a re-plug until the stick is centred

    @property
    def name(self) -> str:
        """The joystick's name as SDL reports it ('' before :meth:`start`)."""
        return self._name

    @property
    def n_axes(self) -> int:
        """Axes of the joystick in use (0 before :meth:`start`)."""
        return 0 if self._stick is None else int(self._stick.get_numaxes())

    @property
    def connected(self) -> bool:
        """True while the joystick in use is plugged in."""
        return self._stick is not None and not self._removed

    def start(self) -> None:
        """Open the configured joystick.

        Raises
        ------
        JoystickError
            If SDL sees no joystick, or none matching ``config.device``; the
            message lists what was found.
        """
        self._pg = _init_pygame()
        self._pg.event.pump()
        self._open(self._choose())
        self._removed = False
        self._last_axes = None

    def _found(self) -> str:
        pg = self._pg
        return ", ".join(f"{i}: {pg.joystick.Joystick(i).get_name()!r}" for i in range(pg.joystick.get_count()))

    def _choose(self) -> int:
        pg, want = self._pg, self.config.device
        count = pg.joystick.get_count()
        if count == 0:
            raise JoystickError(
                "no joystick found: SDL sees 0 joysticks or game controllers; plug one in "
                "(check `ls /dev/input/js*` and permissions on /dev/input/event*)"
            )
        if want is None:
            return 0
        if isinstance(want, int):
            if want < count:
                return want
        else:
            for i in range(count):
                if want.lower() in pg.joystick.Joystick(i).get_name().lower():
                    return i
        raise JoystickError(f"no joystick matches device = {want!r}; found {self._found()}")

    def _open(self, index: int) -> None:
        stick = self._pg.joystick.Joystick(index)
        stick.init()
        needed = max(self.config.axis_linear, self.config.axis_angular) + 1
        if stick.get_numaxes() < needed:
            raise JoystickError(
                f"joystick {stick.get_name()!r} has {stick.get_numaxes()} axes; the protocol uses axis "
                f"{needed - 1} (axis_linear = {self.config.axis_linear}, axis_angular = {self.config.axis_angular})"
            )
        self._stick = stick
        self._instance_id = stick.get_instance_id()
        self._name = stick.get_name()
        self._count = self._pg.joystick.get_count()
        log.info("joystick %r opened (%d axes)", self._name, stick.get_numaxes())

    def _check_connection(self, now: float) -> None:
        pg = self._pg
        removed = added = False
        for event in get_events([pg.JOYDEVICEREMOVED, pg.JOYDEVICEADDED]):
            if event.type == pg.JOYDEVICEREMOVED and event.instance_id == self._instance_id:
                removed = True
            elif event.type == pg.JOYDEVICEADDED:
                added = True
        # Motion events are not used (state is read directly); keep the queue small.
        pg.event.clear([pg.JOYAXISMOTION, pg.JOYBUTTONDOWN, pg.JOYBUTTONUP, pg.JOYHATMOTION, pg.JOYBALLMOTION])
        count = pg.joystick.get_count()
        if count != self._count:  # the device list changed: someone may have taken the events
            self._count = count
            ids = {pg.joystick.Joystick(i).get_instance_id() for i in range(count)}
            removed = removed or self._instance_id not in ids
            added = added or bool(ids)
        if removed and not self._removed:
            self._removed = True
            self.events("fault", reason="joystick_removed", detail=self._name)
            log.warning("joystick %r unplugged: robot stopped", self._name)
        if self._removed and added and pg.joystick.get_count() > 0:
            try:
                self._open(self._choose())
            except JoystickError as exc:
                log.warning("joystick plugged in but not usable: %s", exc)
                return
            self._removed = False
            self._rearmed = False
            self.events("fault", reason="joystick_reconnected", detail=self._name)

    def poll(self, now: float) -> Velocity:
        """Pump SDL's events and map the stick to a velocity.

        Returns :data:`Velocity.ZERO` before :meth:`start`, after :meth:`stop`,
        while the joystick is unplugged, and after a re-plug until the stick
        has been centred once.
        """
        if self._stick is None:
            return Velocity.ZERO
        self._check_connection(now)
        if self._removed:
            return Velocity.ZERO
        cfg = self.config
        axes = (self._stick.get_axis(cfg.axis_linear), self._stick.get_axis(cfg.axis_angular))
        if self._last_axes is None or max(abs(a - b) for a, b in zip(axes, self._last_axes, strict=True)) >= 0.01:
            self._last_axes = axes
            self.events("input", axes=[round(a, 3) for a in axes], source="joystick")
        velocity = axes_to_velocity(axes[0], axes[1], cfg)
        if not self._rearmed:
            if velocity != Velocity.ZERO:
                return Velocity.ZERO
            self._rearmed = True
        return velocity

    def stop(self) -> None:
        """Release the joystick; later polls return zero."""
        if self._stick is not None:
            try:
                self._stick.quit()
            except Exception:  # noqa: BLE001  (SDL may already have dropped it)
                log.debug("joystick quit failed", exc_info=True)
        self._stick = None
