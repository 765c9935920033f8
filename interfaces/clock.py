"""Clocks: the real monotonic clock and a manually advanced one for simulation.

Everything time-dependent (safety-gate watchdog, decoder windows, voice turn
timeouts, the trial loop) takes a :class:`Clock`, so the simulated study runs
faster than real time with the same code as a live session.
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "ManualClock", "MonotonicClock"]


@runtime_checkable
class Clock(Protocol):
    """A source of time in seconds."""

    def now(self) -> float:
        """Current time, s."""
        ...


class MonotonicClock:
    """The process's monotonic clock (``time.monotonic``), s."""

    def now(self) -> float:
        return time.monotonic()


class ManualClock:
    """A clock that only moves when told to (simulated, faster than real time).

    Parameters
    ----------
    start : float
        Initial time, s.
    """

    def __init__(self, start: float = 0.0) -> None:
        self._t = float(start)

    def now(self) -> float:
        return self._t

    def advance(self, dt: float) -> float:
        """Move time forward by ``dt`` s (must be >= 0) and return the new time."""
        if not dt >= 0.0:
            raise ValueError(f"clock step {dt!r} must be a non-negative number of seconds")
        self._t += dt
        return self._t
