"""The safety gate: the one place every base velocity passes before it leaves.

Every robot link (``sim``, ``dds``, ``ros2``) owns one :class:`SafetyGate` and
writes to the wire only what the gate hands to its ``publish`` callback. The
gate is driven by time from an injected :class:`~interfaces.clock.Clock`, so the
same gate serves a live session (monotonic clock, a 20 Hz publisher thread
calling :meth:`SafetyGate.tick`) and the faster-than-real-time simulated study
(simulated clock, the simulation calling :meth:`SafetyGate.tick` at every
20 Hz step of simulated time).

Rules, in the order they are applied to every output:

1. closed or emergency stop latched -> zero (the stop latches until
   :meth:`SafetyGate.clear_estop`);
2. the caller sent nothing new for ``watchdog_s`` -> zero (``watchdog`` event);
3. a NaN or infinite command -> zero (``nan`` event);
4. linear clamped to ``0..max_linear`` (never reverse), angular to
   ``|angular| <= max_angular`` (``clamped`` event);
5. speeding up is rate-limited to ``max_linear_accel``; slowing down and
   stopping are immediate.

Events are reported once when a condition starts, not at every tick.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from interfaces.clock import Clock, MonotonicClock
from interfaces.events import EventSink, null_sink
from interfaces.types import Velocity

__all__ = ["SafetyGate", "SafetyLimits"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class SafetyLimits:
    """Limits the gate enforces (one condition of the protocol).

    Attributes
    ----------
    max_linear : float
        Highest forward speed, m/s (> 0). Reverse is never sent.
    max_angular : float
        Highest yaw rate magnitude, rad/s (> 0).
    max_linear_accel : float
        Highest rate of increase of the forward speed, m/s^2 (> 0).
    watchdog_s : float
        Nothing new from the caller for this long -> zero, s (> 0).
    publish_rate_hz : float
        Rate at which the current command is republished, Hz (> 0).
    """

    max_linear: float
    max_angular: float
    max_linear_accel: float = 0.5
    watchdog_s: float = 0.3
    publish_rate_hz: float = 20.0

    def __post_init__(self) -> None:
        for name in ("max_linear", "max_angular", "max_linear_accel", "watchdog_s", "publish_rate_hz"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"safety limit {name}={value!r} must be a finite number > 0")

    @classmethod
    def from_mapping(cls, protocol: Mapping[str, Any], condition: str) -> SafetyLimits:
        """Limits for ``condition`` from a parsed protocol (``[safety]``, ``[conditions.<c>]``).

        Parameters
        ----------
        protocol : mapping
            The parsed protocol TOML (needs ``safety``, ``conditions`` and
            ``study.control_rate_hz``; missing optional keys take defaults).
        condition : str
            A key of ``[conditions]``, e.g. ``"tactile"``.

        Raises
        ------
        ValueError
            If the condition or a required limit is missing or not a positive number.
        """
        conditions = protocol.get("conditions", {})
        if condition not in conditions:
            raise ValueError(f"condition {condition!r} is not in the protocol; expected one of {sorted(conditions)}")
        cond = conditions[condition]
        safety = protocol.get("safety", {})
        try:
            return cls(
                max_linear=float(cond["max_linear"]),
                max_angular=float(cond["max_angular"]),
                max_linear_accel=float(safety.get("max_linear_accel", 0.5)),
                watchdog_s=float(safety.get("watchdog_s", 0.3)),
                publish_rate_hz=float(protocol.get("study", {}).get("control_rate_hz", 20.0)),
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(
                f"[conditions.{condition}] needs numeric max_linear and max_angular, got {dict(cond)!r}"
            ) from exc


class SafetyGate:
    """Clamps, checks and rate-limits velocity commands, then publishes them.

    Thread-safe: a caller thread may :meth:`command` while a publisher thread
    calls :meth:`tick`.

    Parameters
    ----------
    limits : SafetyLimits
        The limits to enforce (change them later with :meth:`set_limits`).
    publish : callable, optional
        ``publish(velocity)`` writes one command to the robot; called by every
        :meth:`command`, :meth:`tick`, :meth:`estop` and :meth:`close`.
    clock : Clock, optional
        Time source for the watchdog and the acceleration limit (default:
        monotonic).
    events : EventSink, optional
        Receives ``safety`` events (``reason`` in nan, clamped, watchdog,
        estop, estop_cleared).
    """

    def __init__(
        self,
        limits: SafetyLimits,
        publish: Callable[[Velocity], None] | None = None,
        *,
        clock: Clock | None = None,
        events: EventSink = null_sink,
    ) -> None:
        self._limits = limits
        self._publish = publish
        self._clock = clock if clock is not None else MonotonicClock()
        self._events = events
        self._lock = threading.RLock()
        self._target = Velocity.ZERO  # checked and clamped, before the ramp
        self._output = Velocity.ZERO  # what was last published
        self._last_command_t: float | None = None
        self._last_output_t: float | None = None
        self._estop = False
        self._closed = False
        self._active: set[str] = set()  # conditions reported and still present

    # -- public state -------------------------------------------------------

    @property
    def limits(self) -> SafetyLimits:
        """The limits in force."""
        return self._limits

    @property
    def output(self) -> Velocity:
        """The velocity last published (after every rule)."""
        return self._output

    @property
    def last_output_t(self) -> float | None:
        """Clock time of the last output, s (None before the first)."""
        return self._last_output_t

    @property
    def estopped(self) -> bool:
        """True while an emergency stop is latched."""
        return self._estop

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._closed

    @property
    def period_s(self) -> float:
        """Republish period, s (``1 / publish_rate_hz``)."""
        return 1.0 / self._limits.publish_rate_hz

    # -- commands -----------------------------------------------------------

    def set_limits(self, limits: SafetyLimits) -> None:
        """Enforce new limits from the next output on (e.g. a new condition)."""
        with self._lock:
            self._limits = limits
            self._target = self._check(self._target, report=False)

    def command(self, velocity: Velocity) -> Velocity:
        """Take a new command from the caller, publish the gated output, return it.

        Never raises for a bad value: NaN, inf, reverse and too-fast commands are
        replaced (zero or clamped) and reported as ``safety`` events.
        """
        with self._lock:
            now = self._clock.now()
            self._last_command_t = now
            self._active.discard("watchdog")
            self._target = self._check(velocity, report=True)
            return self._emit(now)

    def tick(self) -> Velocity:
        """Re-evaluate (watchdog, ramp) and republish the current output; return it.

        Call at ``publish_rate_hz``: a publisher thread on real links, the
        simulation's step on the sim link.
        """
        with self._lock:
            return self._emit(self._clock.now())

    def stop(self) -> Velocity:
        """Command zero now (not latched); the next command moves again."""
        return self.command(Velocity.ZERO)

    def estop(self, reason: str = "estop") -> Velocity:
        """Latch an emergency stop: publish zero now and until :meth:`clear_estop`."""
        with self._lock:
            if not self._estop:
                self._estop = True
                log.warning("emergency stop latched (%s)", reason)
                self._events("safety", reason="estop", detail=reason)
            self._target = Velocity.ZERO
            return self._emit(self._clock.now())

    def clear_estop(self) -> None:
        """Release a latched emergency stop; the robot stays still until a new command."""
        with self._lock:
            if self._estop:
                self._estop = False
                self._target = Velocity.ZERO
                self._last_command_t = None
                log.info("emergency stop cleared")
                self._events("safety", reason="estop_cleared")

    def close(self) -> Velocity:
        """Publish zero and refuse to move again (further outputs are zero)."""
        with self._lock:
            self._closed = True
            self._target = Velocity.ZERO
            return self._emit(self._clock.now())

    # -- rules --------------------------------------------------------------

    def _report(self, reason: str, present: bool, **fields: Any) -> None:
        """Send one ``safety`` event when ``reason`` starts being present."""
        if present and reason not in self._active:
            self._active.add(reason)
            self._events("safety", reason=reason, **fields)
        elif not present:
            self._active.discard(reason)

    def _check(self, velocity: Velocity, *, report: bool) -> Velocity:
        """Rules 3 and 4: refuse non-finite values, clamp to the limits."""
        try:
            linear, angular = float(velocity.linear), float(velocity.angular)
        except (AttributeError, TypeError, ValueError):
            linear, angular = math.nan, math.nan
        finite = math.isfinite(linear) and math.isfinite(angular)
        if report:
            self._report("nan", not finite, linear=repr(linear), angular=repr(angular))
        if not finite:
            return Velocity.ZERO
        lim = self._limits
        clamped = Velocity(min(max(linear, 0.0), lim.max_linear), min(max(angular, -lim.max_angular), lim.max_angular))
        if report:
            self._report("clamped", clamped != Velocity(linear, angular), linear=linear, angular=angular)
        return clamped

    def _emit(self, now: float) -> Velocity:
        """Compute the output at ``now`` from the target and publish it."""
        target = self._target
        if self._closed or self._estop:
            target = Velocity.ZERO
        elif self._last_command_t is None:
            target = Velocity.ZERO
        else:
            # A clock that ran backwards is as untrustworthy as a silent caller.
            stale = now - self._last_command_t > self._limits.watchdog_s or now < self._last_command_t
            if stale:
                self._report("watchdog", True, silent_s=now - self._last_command_t)
                self._target = target = Velocity.ZERO
        # Speeding up is rate-limited; the step is bounded by one period so a
        # long gap between outputs never allows a jump. Slowing down is immediate.
        dt = 0.0 if self._last_output_t is None else now - self._last_output_t
        dt = min(max(dt, 0.0), self.period_s)
        previous = self._output
        linear = target.linear
        if linear > previous.linear:
            linear = min(linear, previous.linear + self._limits.max_linear_accel * dt)
        out = Velocity(linear, target.angular)
        self._output = out
        self._last_output_t = now
        if self._publish is not None:
            self._publish(out)
        return out
