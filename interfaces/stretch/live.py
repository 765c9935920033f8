"""What the live links (``dds``, ``ros2``) share: the gate, its 20 Hz publisher, odometry health.

A subclass supplies only the middleware: :meth:`LiveLink._write_twist` (put one
Twist on the wire), the optional intent and tactile writers, and
:meth:`LiveLink._release` (tear the middleware down); it feeds every odometry
message to ``self.monitor.accept(...)`` and calls :meth:`LiveLink._begin` once
its entities exist.

How a trial loop drives a live link (real time; the link's own thread
republishes the gate's output at 20 Hz, zeros included)::

    with open_robot_link("dds", limits=limits, domain=7, events=log) as link:
        while running:
            try:
                link.send(controller.poll(clock.now()))
            except RobotLinkError:
                ...           # lost: the robot is stopped; log, wait, retry
            odom = link.latest_odometry()
            wait_for_next_period()      # 20 Hz

``send`` raises :class:`~interfaces.errors.RobotLinkError` while no odometry
has arrived for ``odometry_timeout_s`` (or none ever, ``startup_s`` after the
start); the gate is set to zero then, and sending works again once odometry is
back.
"""

from __future__ import annotations

import logging
import math
import threading
from types import TracebackType

from interfaces.clock import Clock, MonotonicClock
from interfaces.compat import Self
from interfaces.errors import RobotLinkError
from interfaces.events import EventSink, null_sink
from interfaces.stretch.health import OdometryMonitor
from interfaces.stretch.safety import SafetyGate, SafetyLimits
from interfaces.types import Intent, OdometrySample, TactileFrame, Velocity

__all__ = ["LiveLink"]

log = logging.getLogger(__name__)


class LiveLink:
    """Base class of the middleware links.

    Parameters
    ----------
    limits : SafetyLimits
        The safety gate's limits.
    clock : Clock, optional
        Time source (default: monotonic).
    events : EventSink, optional
        Receives ``safety`` and ``fault`` events.
    odometry_timeout_s : float
        No odometry for this long -> lost, s.
    startup_s : float
        No odometry this long after the start -> the link never came up, s.
    max_linear, max_angular : float
        The base's top speeds, for the odometry jump check (m/s, rad/s).
    """

    def __init__(
        self,
        limits: SafetyLimits,
        *,
        clock: Clock | None = None,
        events: EventSink = null_sink,
        odometry_timeout_s: float = 0.6,
        startup_s: float = 2.0,
        max_linear: float = 0.3,
        max_angular: float = 1.0,
    ) -> None:
        self._clock = clock if clock is not None else MonotonicClock()
        self._events = events
        self.gate = SafetyGate(limits, self._safe_write, clock=self._clock, events=events)
        self.monitor = OdometryMonitor(
            clock=self._clock,
            events=events,
            timeout_s=odometry_timeout_s,
            startup_s=startup_s,
            max_linear=max_linear,
            max_angular=max_angular,
            hint=self.hint,
            on_restore=self._on_restored,
        )
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._write_failed = False
        self.mode: str | None = None  # the driver's /mode, None until reported
        self.runstopped: bool | None = None  # the robot's runstop state, None until reported
        self._runstop_reported = threading.Event()

    # -- for subclasses -----------------------------------------------------

    def _write_twist(self, velocity: Velocity) -> None:
        raise NotImplementedError

    def _write_intent(self, intent: Intent) -> None:
        """Publish an intent (optional for a middleware)."""

    def _write_tactile(self, frame: TactileFrame) -> None:
        """Publish a tactile frame (optional for a middleware)."""

    def _release(self) -> None:
        """Tear down the middleware entities."""

    def hint(self) -> str:
        """What the user should check when no odometry comes (subclasses name their setup)."""
        return "check that the robot's driver is running and publishing /odom"

    _switch_requested: bool = False  # set by a subclass that asked for navigation mode at start
    navigation_mode: bool | None = None  # True once the driver confirmed navigation mode; None: not asked

    def switch_to_navigation_mode(self, timeout: float = 2.0) -> bool:
        """Ask the driver for navigation mode; True if it switched (subclasses that can, override)."""
        return False

    def _on_restored(self) -> None:
        """Odometry is back after a loss: a restarted driver starts in position
        mode again, so ask once more (off the monitor's thread)."""
        if self._switch_requested:
            threading.Thread(target=self._renavigate, name="navigation-mode", daemon=True).start()

    def _renavigate(self) -> None:
        try:
            self.switch_to_navigation_mode()
        except Exception as exc:  # noqa: BLE001 - the link may be closing under us
            log.warning("could not ask for navigation mode again: %s", exc)

    def _begin(self) -> None:
        """Start the odometry timers and the 20 Hz publisher thread."""
        self.monitor.start()
        self._thread = threading.Thread(target=self._republish, name=f"{type(self).__name__}-20Hz", daemon=True)
        self._thread.start()

    def _on_runstop(self, runstopped: bool) -> None:
        """The robot reports its runstop state (``/is_runstopped``).

        Pressing the runstop latches the gate's emergency stop, so releasing
        the runstop never restarts the base by itself: clear it with
        :meth:`clear_estop`.
        """
        runstopped = bool(runstopped)
        if runstopped != self.runstopped:
            self._events("robot_state", runstopped=runstopped)
        if runstopped and not self.runstopped:
            self.gate.estop("runstop")
        elif self.runstopped and not runstopped:
            log.info("runstop released; the link stays stopped until clear_estop()")
            self._events("safety", reason="runstop_released", detail="the gate stays latched until clear_estop()")
        self.runstopped = runstopped
        self._runstop_reported.set()

    def _on_mode(self, mode: str) -> None:
        """The driver reports its mode (``/mode``: navigation, position, ...)."""
        if mode != self.mode:
            self.mode = mode
            self._events("robot_state", mode=mode)

    def wait_runstop_state(self, timeout: float) -> bool | None:
        """The robot's runstop state, waiting at most ``timeout`` s for its first report (None: none came)."""
        self._runstop_reported.wait(timeout)
        return self.runstopped

    # -- internals ----------------------------------------------------------

    def _safe_write(self, velocity: Velocity) -> None:
        try:
            self._write_twist(velocity)
        except Exception as exc:  # noqa: BLE001 - a middleware error must not kill the gate
            if not self._write_failed:
                self._write_failed = True
                log.error("could not publish a Twist: %s", exc)
                self._events("fault", reason="publish_failed", detail=str(exc))
        else:
            self._write_failed = False

    def _republish(self) -> None:
        """Keep the wire at 20 Hz: tick whenever a period passed without an output.

        A caller sending at 20 Hz already publishes every period, so the thread
        then only watches; when the caller stops, it republishes (and the
        watchdog turns the output to zero).
        """
        period = self.gate.period_s
        while True:
            last = self.gate.last_output_t
            wait = period if last is None else last + period - self._clock.now()
            if wait > 0.002:
                if self._stop.wait(wait):
                    return
                continue
            if self._stop.is_set():
                return
            self.gate.tick()
            try:
                self.monitor.check()
            except RobotLinkError:
                self.gate.stop()

    # -- RobotLink ----------------------------------------------------------

    def send(self, velocity: Velocity) -> None:
        """Command ``velocity`` through the safety gate.

        Raises
        ------
        RobotLinkError
            While odometry is missing (the base is commanded zero then).
        """
        if self.gate.closed:
            raise RobotLinkError(f"{type(self).__name__} is closed; open a new link")
        try:
            self.monitor.check()
        except RobotLinkError:
            self.gate.stop()
            raise
        self.gate.command(velocity)

    def latest_odometry(self) -> OdometrySample | None:
        """The last trusted odometry sample (``t``: this link's clock at arrival), or None."""
        return self.monitor.latest

    def next_odometry(self, timeout: float = 1.0) -> OdometrySample | None:
        """Block until a sample newer than the current one arrives (at most ``timeout`` s)."""
        latest = self.monitor.latest
        return self.monitor.wait_next(-math.inf if latest is None else latest.t, timeout)

    def wait_for_odometry(self, timeout: float | None = None) -> OdometrySample:
        """Block until the first odometry sample (at most ``timeout`` s, default ``startup_s``).

        Raises
        ------
        RobotLinkError
            Naming what to check, when none came.
        """
        timeout = self.monitor.startup_s if timeout is None else timeout
        if not self.monitor.wait_first(timeout):
            raise RobotLinkError(self.monitor.report_startup_failure())
        sample = self.monitor.latest
        assert sample is not None
        return sample

    def publish_intent(self, intent: Intent) -> None:
        """Publish the emitted intent for lab tools (never raises)."""
        try:
            self._write_intent(intent)
        except Exception as exc:  # noqa: BLE001 - telemetry for lab tools never stops the trial
            log.warning("could not publish intent %r: %s", intent, exc)

    def publish_tactile(self, frame: TactileFrame) -> None:
        """Publish a tactile frame for lab tools (never raises)."""
        try:
            self._write_tactile(frame)
        except Exception as exc:  # noqa: BLE001 - telemetry for lab tools never stops the trial
            log.warning("could not publish a tactile frame: %s", exc)

    def set_limits(self, limits: SafetyLimits) -> None:
        """Enforce new safety limits (e.g. at a new condition)."""
        self.gate.set_limits(limits)

    @property
    def output(self) -> Velocity:
        """The velocity that last left the safety gate (``gate.output``)."""
        return self.gate.output

    @property
    def estopped(self) -> bool:
        """True while the gate's emergency stop is latched."""
        return self.gate.estopped

    def estop(self, reason: str = "estop") -> None:
        """Latch an emergency stop (see :meth:`SafetyGate.estop`)."""
        self.gate.estop(reason)

    def clear_estop(self) -> None:
        """Release a latched emergency stop."""
        self.gate.clear_estop()

    def close(self) -> None:
        """Publish zero, stop the publisher thread, release the middleware. Idempotent."""
        if self.gate.closed and self._thread is None:
            return
        self.gate.close()
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._safe_write(Velocity.ZERO)
        self._release()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
