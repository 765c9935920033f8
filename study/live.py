"""What the trial loop and the experimenter console hand each other.

The trial loop builds one :class:`LiveSnapshot` per control tick (20 Hz) and
passes it to whatever draws it (``study.ui.console.Console.update``). The
snapshot is a frozen value: the console never reaches back into live objects.
The console answers with :class:`ConsoleEvent` values, the experimenter's keys.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from interfaces.compat import StrEnum
from interfaces.types import Intent, OdometrySample, Pose2D, Velocity

__all__ = ["ConsoleAction", "ConsoleEvent", "LiveSnapshot", "LiveView"]


def _empty_taxels() -> NDArray[np.float64]:
    return np.zeros((11, 5), dtype=np.float64)


@dataclass(frozen=True, slots=True)
class LiveSnapshot:
    """What the experimenter sees at one instant of a trial.

    Attributes
    ----------
    elapsed_s : float
        Time since the trial started, s (trial clock).
    phase : str
        The last phase reached: one of the protocol's ``[task].phases``
        ("start", "reached_table", "picked_bottle", "returned").
    condition : str
        The condition running ("voice", "joystick", "tactile").
    participant_id : str
        Pseudonymous participant ID (without the ``sub-`` prefix).
    taxels : ndarray of shape (11, 5)
        Latest tactile frame (zeros outside the tactile condition), float.
    raw_intent : Intent or None
        Latest classifier output before the output filter (tactile only).
    emitted_intent : Intent or None
        Latest intent emitted by the output filter (tactile), or the command
        decoded by the voice controller; None when there is none.
    buffer : tuple of Intent
        The output filter's buffer, oldest first (empty when not tactile).
    commanded : Velocity
        What left the safety gate on this tick, m/s and rad/s.
    measured : OdometrySample or None
        Latest odometry, or None before the first sample.
    trail : tuple of Pose2D
        Recent robot poses, oldest first (m, m, rad), for the room map.
    estop : bool
        True while the emergency stop is latched.
    simulated : bool
        True when the participant and robot are simulated.
    """

    elapsed_s: float
    phase: str
    condition: str = ""
    participant_id: str = ""
    taxels: NDArray[np.float64] = field(default_factory=_empty_taxels)
    raw_intent: Intent | None = None
    emitted_intent: Intent | None = None
    buffer: tuple[Intent, ...] = ()
    commanded: Velocity = Velocity.ZERO
    measured: OdometrySample | None = None
    trail: tuple[Pose2D, ...] = ()
    estop: bool = False
    simulated: bool = False

    def __post_init__(self) -> None:
        taxels = np.asarray(self.taxels, dtype=np.float64)
        if taxels.shape != (11, 5):
            raise ValueError(f"snapshot taxels have shape {taxels.shape!r}, expected (11, 5)")
        taxels = taxels.copy()
        taxels.setflags(write=False)
        object.__setattr__(self, "taxels", taxels)


class ConsoleAction(StrEnum):
    """What an experimenter's key asks of the trial."""

    ESTOP = "estop"  # latch the emergency stop (and press the robot's runstop where the link can)
    PHASE = "phase"  # mark a task phase
    ABORT = "abort"  # end the trial now


@dataclass(frozen=True, slots=True)
class ConsoleEvent:
    """An experimenter action from the console.

    Attributes
    ----------
    kind : ConsoleAction
        ``"estop"``, ``"phase"`` or ``"abort"`` (a plain string is converted).
    value : str or None
        The phase name for ``"phase"`` events, else None.
    key : str
        The pygame key name pressed (``"space"``, ``"t"``), or ``"window"`` when the window closed.

    Raises
    ------
    ValueError
        For an unknown kind, or a ``"phase"`` event without a phase name.
    """

    kind: ConsoleAction
    value: str | None = None
    key: str = ""

    def __post_init__(self) -> None:
        try:
            kind = ConsoleAction(self.kind)
        except ValueError:
            raise ValueError(
                f"console event kind {self.kind!r} is unknown; expected one of {[a.value for a in ConsoleAction]}"
            ) from None
        if kind is ConsoleAction.PHASE and not self.value:
            raise ValueError(f"a console phase event needs a phase name, got {self.value!r}")
        object.__setattr__(self, "kind", kind)


class LiveView(Protocol):
    """Whatever shows the trial live and returns the experimenter's keys (``study.ui.console.Console``)."""

    def update(self, snapshot: LiveSnapshot) -> Sequence[ConsoleEvent]:
        """Show ``snapshot``; return the console events since the last call, in the order they happened."""
        ...
