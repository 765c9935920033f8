"""Odometry health: is the robot there, and is what it says believable?

Shared by the middleware links (``dds``, ``ros2``). The middleware thread hands
every odometry message to :meth:`OdometryMonitor.accept`; the caller's thread
asks :meth:`OdometryMonitor.check`, which raises
:class:`~interfaces.errors.RobotLinkError` while the link is lost.

- No odometry within ``startup_s`` of :meth:`~OdometryMonitor.start`: the
  link never came up (the error says what to check).
- No trusted odometry for ``timeout_s``: the link is lost (``fault`` event
  ``odometry_lost``); it recovers by itself when odometry flows again
  (``fault`` event ``odometry_restored``).
- A message stamped earlier than the previous one (``odometry_backwards``) or
  implying a speed the base cannot reach (``odometry_jump``) is flagged and not
  trusted; trust returns after ``settle`` consecutive consistent messages.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable

from interfaces.clock import Clock
from interfaces.errors import RobotLinkError
from interfaces.events import EventSink
from interfaces.stretch.kinematics import wrap_angle
from interfaces.types import OdometrySample

__all__ = ["OdometryMonitor"]

log = logging.getLogger(__name__)


class OdometryMonitor:
    """Tracks odometry arrival and plausibility for one link.

    Parameters
    ----------
    clock : Clock
        The caller's clock; sample times (``OdometrySample.t``) are its readings
        at arrival, s.
    events : EventSink
        Receives ``fault`` events.
    timeout_s : float
        No trusted odometry for this long -> lost, s.
    startup_s : float
        No odometry this long after :meth:`start` -> the link never came up, s.
    max_linear, max_angular : float
        The base's top speeds (m/s, rad/s); odometry implying more than twice
        these (plus a small tolerance) is a jump.
    hint : callable
        Returns the text telling the user what to check (domain, profile,
        navigation mode), used in the errors.
    settle : int
        Consistent messages needed after a flagged one before trusting again.
    on_restore : callable, optional
        Called (outside the lock) when a lost link is back.
    """

    def __init__(
        self,
        *,
        clock: Clock,
        events: EventSink,
        timeout_s: float,
        startup_s: float,
        max_linear: float,
        max_angular: float,
        hint: Callable[[], str],
        settle: int = 3,
        on_restore: Callable[[], None] | None = None,
    ) -> None:
        self._clock = clock
        self._events = events
        self.timeout_s = timeout_s
        self.startup_s = startup_s
        self._max_linear = max_linear
        self._max_angular = max_angular
        self._hint = hint
        self._settle = settle
        self._on_restore = on_restore
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)
        self._first = threading.Event()
        self._t_start: float | None = None
        self._latest: OdometrySample | None = None  # last trusted
        self._last_trusted_t: float | None = None
        self._prev: tuple[float, float, float, float] | None = None  # stamp, x, y, yaw of the last message
        self._untrusted = 0  # consistent messages still needed
        self._lost = False
        self._startup_reported = False
        self.flagged = 0

    def start(self) -> None:
        """Start the startup timer (call when the link begins listening)."""
        self._t_start = self._clock.now()

    @property
    def latest(self) -> OdometrySample | None:
        """The last trusted sample, or None."""
        return self._latest

    @property
    def lost(self) -> bool:
        """True while the link is considered lost."""
        return self._lost

    def accept(
        self, stamp: float, x: float, y: float, yaw: float, linear: float, angular: float, stamp_ns: int | None = None
    ) -> bool:
        """Take one odometry message (``stamp``: the sender's time stamp, s; ``stamp_ns``: the same, exact).

        Returns True if it was trusted and is now :attr:`latest` (which keeps ``stamp_ns``).
        """
        now = self._clock.now()
        values = (stamp, x, y, yaw, linear, angular)
        with self._lock:
            prev, self._prev = self._prev, (stamp, x, y, yaw)
            reason = ""
            if not all(math.isfinite(v) for v in values):
                reason, detail = "odometry_invalid", f"non-finite odometry {values!r}"
            elif prev is not None:
                dt = stamp - prev[0]
                if dt < 0:
                    reason, detail = "odometry_backwards", f"stamp {stamp:.3f} s is {-dt:.3f} s before the previous one"
                else:
                    dist = math.hypot(x - prev[1], y - prev[2])
                    turn = abs(wrap_angle(yaw - prev[3]))
                    if dist > 2 * self._max_linear * dt + 0.05 or turn > 2 * self._max_angular * dt + 0.1:
                        reason = "odometry_jump"
                        detail = f"moved {dist:.3f} m and {turn:.3f} rad in {dt:.3f} s"
            if reason:
                self.flagged += 1
                self._untrusted = self._settle
                log.warning("odometry not trusted: %s", detail)
                self._events("fault", reason=reason, detail=detail)
                return False
            if self._untrusted:
                self._untrusted -= 1
                return False
            self._latest = OdometrySample(now, x, y, yaw, linear, angular, stamp_ns)
            self._last_trusted_t = now
            self._arrived.notify_all()
        self._first.set()
        return True

    def wait_next(self, after: float, timeout: float) -> OdometrySample | None:
        """The first trusted sample with ``t > after`` (s), waiting at most ``timeout`` s."""
        with self._arrived:
            self._arrived.wait_for(lambda: self._latest is not None and self._latest.t > after, timeout)
            latest = self._latest
        return latest if latest is not None and latest.t > after else None

    def wait_first(self, timeout: float) -> bool:
        """Block until the first trusted sample or ``timeout`` s; True if it came."""
        return self._first.wait(timeout)

    def check(self) -> None:
        """Raise :class:`RobotLinkError` if the link never came up or is lost now.

        Emits ``fault`` events when the link is lost and when it is back.
        """
        now = self._clock.now()
        with self._lock:
            last = self._last_trusted_t
            if last is None:
                if self._t_start is not None and now - self._t_start > self.startup_s:
                    raise RobotLinkError(self.report_startup_failure())
                return
            silent = now - last
            if silent > self.timeout_s:
                if not self._lost:
                    self._lost = True
                    detail = f"no odometry for {silent:.2f} s (limit {self.timeout_s} s); {self._hint()}"
                    log.error("robot link lost: %s", detail)
                    self._events("fault", reason="odometry_lost", detail=detail)
                raise RobotLinkError(f"robot link lost: no odometry for {silent:.2f} s; {self._hint()}")
            restored = self._lost
            self._lost = False
        if restored:
            log.warning("robot link back: odometry is flowing again")
            self._events("fault", reason="odometry_restored", detail="odometry is flowing again")
            if self._on_restore is not None:
                self._on_restore()

    def startup_message(self) -> str:
        """The error text for a link that never received odometry."""
        return f"no odometry within {self.startup_s} s of starting the robot link; {self._hint()}"

    def report_startup_failure(self) -> str:
        """Log the startup failure and send its ``fault`` event (once); return the message."""
        message = self.startup_message()
        if not self._startup_reported:
            self._startup_reported = True
            log.error("%s", message)
            self._events("fault", reason="no_odometry", detail=message)
        return message
