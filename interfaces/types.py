"""Core value types and the device protocols shared by every layer.

The integer labels of :class:`Intent` (0..4, in declaration order) are a fixed
contract: trained models, recorded calibration data and analysis scripts use them.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from types import TracebackType
from typing import ClassVar, NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from interfaces.compat import Self, StrEnum

__all__ = [
    "INTENT_LABELS",
    "Controller",
    "Intent",
    "OdometrySample",
    "Pose2D",
    "RobotLink",
    "RunstopLink",
    "SimulatedLink",
    "TactileFrame",
    "TactileInput",
    "TactileSource",
    "Velocity",
]


class Intent(StrEnum):
    """A navigation intent. ``Intent.label`` is the fixed integer label 0..4."""

    TURN_LEFT = "turn_left"
    TURN_RIGHT = "turn_right"
    SPEED_UP = "speed_up"
    STOP = "stop"
    NEUTRAL = "neutral"

    @property
    def label(self) -> int:
        """Integer class label (0..4) used by classifiers and stored data."""
        return _LABEL_OF[self]

    @classmethod
    def from_label(cls, label: int) -> Intent:
        """Return the intent for an integer label 0..4.

        Raises
        ------
        ValueError
            If ``label`` is not an integer in 0..4.
        """
        if isinstance(label, int | np.integer) and not isinstance(label, bool):
            if 0 <= int(label) < len(INTENT_LABELS):
                return INTENT_LABELS[int(label)]
        raise ValueError(f"intent label {label!r} is not one of 0..4")


INTENT_LABELS: tuple[Intent, ...] = tuple(Intent)
_LABEL_OF: dict[Intent, int] = {intent: i for i, intent in enumerate(INTENT_LABELS)}


class TactileFrame(NamedTuple):
    """One frame of the tactile skin.

    Attributes
    ----------
    t : float
        Monotonic arrival time, s.
    taxels : ndarray of shape (11, 5)
        Pressure per taxel (rows around the circumference, columns along the
        handle's axis), tared and scaled, float.
    seq : int
        Sequence number from the sensor (wraps at the wire format's width).
    """

    t: float
    taxels: NDArray[np.floating]
    seq: int


@dataclass(frozen=True, slots=True)
class Velocity:
    """A base velocity command, REP-103 signs.

    Attributes
    ----------
    linear : float
        Forward speed, m/s (positive forward).
    angular : float
        Yaw rate, rad/s (positive turns left, counter-clockwise).
    """

    linear: float = 0.0
    angular: float = 0.0

    ZERO: ClassVar[Velocity]

    def is_finite(self) -> bool:
        """True when both components are finite numbers."""
        return math.isfinite(self.linear) and math.isfinite(self.angular)


Velocity.ZERO = Velocity(0.0, 0.0)


class Pose2D(NamedTuple):
    """A planar pose: x, y in m, yaw in rad (REP-103, counter-clockwise)."""

    x: float
    y: float
    yaw: float


class OdometrySample(NamedTuple):
    """One odometry reading.

    Attributes
    ----------
    t : float
        Time stamp, s (the link's clock: monotonic or simulated).
    x, y : float
        Position in the odometry frame, m.
    yaw : float
        Heading, rad, counter-clockwise from the x axis.
    linear : float
        Measured forward speed, m/s.
    angular : float
        Measured yaw rate, rad/s.
    stamp_ns : int or None
        The robot's own header stamp as it sent it (ROS time, ns since the
        Unix epoch); None for a simulated base.
    """

    t: float
    x: float
    y: float
    yaw: float
    linear: float
    angular: float
    stamp_ns: int | None = None

    @property
    def pose(self) -> Pose2D:
        """The pose part of the sample."""
        return Pose2D(self.x, self.y, self.yaw)


@runtime_checkable
class Controller(Protocol):
    """An input device that turns a participant's actions into velocities.

    The trial loop calls :meth:`poll` at a fixed rate (20 Hz) and sends what it
    returns through the robot link's safety gate.
    """

    def start(self) -> None:
        """Open the device and begin accepting input."""
        ...

    def poll(self, now: float) -> Velocity:
        """Return the velocity wanted at time ``now`` (s, the trial's clock)."""
        ...

    def stop(self) -> None:
        """Release the device; later polls return :data:`Velocity.ZERO`."""
        ...


@runtime_checkable
class TactileInput(Protocol):
    """A controller that takes tactile frames (the tactile controller).

    The trial loop hands it every frame its feed delivers, oldest first, and
    shows the decoder's state on the experimenter console.
    """

    def feed(self, frame: TactileFrame) -> object:
        """Take one frame (stamped on the trial's clock); what it returns is not used by the loop."""
        ...

    @property
    def last_raw(self) -> Intent | None:
        """The classifier's latest prediction before the output filter, or None before the first."""
        ...

    @property
    def buffer(self) -> tuple[Intent, ...]:
        """The output filter's buffer of raw predictions, oldest first."""
        ...


@runtime_checkable
class RunstopLink(Protocol):
    """A link that can press (and release) the robot's own runstop (``/runstop`` on a Stretch)."""

    def request_runstop(self, pressed: bool = True, timeout: float = 1.0) -> tuple[bool, str]:
        """Ask the robot to runstop; ``(success, message)``, never raises."""
        ...


@runtime_checkable
class RobotLink(Protocol):
    """A connection to a (real, stand-in or simulated) Stretch base.

    Every link sends through the shared safety gate; besides sending and
    odometry it exposes what left the gate, the gate's emergency-stop latch
    and the study's telemetry topics. This is everything the trial loop uses
    (``study.trial``); :class:`SimulatedLink` adds stepping simulated time and
    :class:`RunstopLink` the robot's own runstop.
    """

    def send(self, velocity: Velocity) -> None:
        """Command a base velocity (clamped and checked by the safety gate)."""
        ...

    def latest_odometry(self) -> OdometrySample | None:
        """The most recent odometry sample, or None before the first one."""
        ...

    @property
    def output(self) -> Velocity:
        """The velocity that last left the safety gate (m/s, rad/s); zero before the first."""
        ...

    @property
    def estopped(self) -> bool:
        """True while the gate's emergency stop is latched (the console's, or the robot's runstop)."""
        ...

    def estop(self, reason: str = "estop") -> None:
        """Latch the gate's emergency stop: zero now and until :meth:`clear_estop`."""
        ...

    def clear_estop(self) -> None:
        """Release a latched emergency stop; the base stays still until a new command."""
        ...

    def publish_intent(self, intent: Intent) -> None:
        """Publish the emitted intent for lab tools (``/tacnav/intent``; a no-op where no one listens)."""
        ...

    def publish_tactile(self, frame: TactileFrame) -> None:
        """Publish a tactile frame for lab tools (``/tacnav/tactile``; a no-op where no one listens)."""
        ...

    def close(self) -> None:
        """Stop the base (publish zero) and release the connection."""
        ...

    def __enter__(self) -> Self: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


@runtime_checkable
class SimulatedLink(RobotLink, Protocol):
    """A robot link on simulated time (``sim``): the trial loop advances it."""

    def step(self, dt: float) -> None:
        """Advance the link's (manual) clock by ``dt`` s and simulate up to it."""
        ...


@runtime_checkable
class TactileSource(Protocol):
    """A stream of tactile frames (serial sensor or simulated skin)."""

    def __iter__(self) -> Iterator[TactileFrame]: ...

    def close(self) -> None:
        """Release the device."""
        ...
