"""The tactile controller: the paper's robot control on top of the streaming decoder.

:class:`TactileController` is pure and clock-driven: the caller pushes frames
with :meth:`~TactileController.feed` and asks for the velocity with
:meth:`~TactileController.poll` at its own time (the simulated study does both
with a :class:`~interfaces.clock.ManualClock`). :class:`LiveTactileController`
is the thin threaded wrapper for a session: a thread reads a tactile source
and feeds the core; the trial loop polls.

Control (paper, Section III-B; every number from :class:`TactileConfig`):

* turn_left / turn_right: yaw rate +turn_rate / -turn_rate (REP-103, positive
  turns left) while that intent is emitted; the forward speed is kept;
* each emitted speed_up adds speed_step to the forward speed, up to max_linear;
* stop: linear and angular zero at once;
* neutral: stop turning, keep the forward speed; never reverse.

Safety: a released grip (sum of tared taxels below the threshold for more
than grip_release_s; it counts as held again only after grip_restore_s at or
above it, so one noisy frame changes nothing), sensor silence (no valid frame for sensor_silence_s) or
a sensor error halts (zero) and resets the decoder; each is logged once per
episode as a ``safety`` (``grip_released``, ``sensor_silent``) or ``fault``
event with its reason. Frames with NaN, inf, a wrong shape or a time that
does not advance are dropped and counted.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from interfaces.clock import Clock, MonotonicClock
from interfaces.errors import SensorError
from interfaces.events import EventSink, null_sink
from interfaces.tactile.config import TactileConfig
from interfaces.tactile.decoder import DecoderStep, IntentClassifier, StreamingDecoder
from interfaces.types import Intent, TactileFrame, TactileSource, Velocity

__all__ = ["LiveTactileController", "TactileConfig", "TactileController", "grip_threshold_from_calibration"]

logger = logging.getLogger(__name__)


def grip_threshold_from_calibration(
    windows: ArrayLike, released: ArrayLike | None = None, *, fraction: float = 0.4
) -> float:
    """A grip-release threshold on total pressure from a participant's calibration.

    Parameters
    ----------
    windows : array_like of shape (n, T, 11, 5)
        Calibration windows (the hand is on the handle in every intent).
    released : array_like of shape (m, 11, 5), optional
        Frames with the hand off (the tare recording).
    fraction : float
        Without ``released``: this fraction of the 1st percentile of the held
        frames' totals.

    Returns
    -------
    float
        With ``released``: halfway between the released frames' 99th
        percentile total and the held frames' 1st percentile.
    """
    held = np.asarray(windows, dtype=float)
    if held.ndim != 4 or held.shape[2:] != (11, 5):
        raise ValueError(f"calibration windows must have shape (n, T, 11, 5), got {held.shape!r}")
    low = float(np.percentile(held.sum(axis=(-2, -1)), 1))
    if released is None:
        return fraction * low
    off = np.asarray(released, dtype=float)
    if off.ndim != 3 or off.shape[1:] != (11, 5):
        raise ValueError(f"released frames must have shape (m, 11, 5), got {off.shape!r}")
    high = float(np.percentile(off.sum(axis=(-2, -1)), 99))
    if high >= low:
        raise ValueError(f"released total pressure {high:.3g} is not below the held total {low:.3g}")
    return 0.5 * (high + low)


class TactileController:
    """Clock-driven tactile controller (implements :class:`~interfaces.types.Controller`).

    Parameters
    ----------
    config : TactileConfig
    classifier : IntentClassifier
        Fitted on raw windows (n, window_samples, 11, 5), labels 0..4.
    events : EventSink
        Receives ``intent`` (every decoder step), ``safety`` and ``fault`` events.
    grip_threshold : float, optional
        The participant's threshold from calibration; default the config's.
    """

    name = "tactile"

    def __init__(
        self,
        config: TactileConfig,
        classifier: IntentClassifier,
        *,
        events: EventSink = null_sink,
        grip_threshold: float | None = None,
    ) -> None:
        self.config = config
        self.grip_threshold = config.grip_threshold if grip_threshold is None else float(grip_threshold)
        if not (math.isfinite(self.grip_threshold) and self.grip_threshold > 0):
            raise ValueError(f"grip threshold {grip_threshold!r} must be a positive number")
        self.decoder = StreamingDecoder(
            classifier,
            config.make_filter(),
            window_s=config.window_s,
            step_s=config.step_s,
            window_samples=config.window_samples,
            max_gap_s=config.sensor_silence_s,
        )
        self._events = events
        self.bad_frames = 0
        self._started = False
        self._reset_state()

    def _reset_state(self) -> None:
        self._linear = 0.0
        self._angular = 0.0
        self._last_frame_t: float | None = None
        self._first_poll: float | None = None
        self._low_since: float | None = None
        self._high_since: float | None = None
        self._released = False
        self._silent = False
        self._fault: str | None = None
        self._in_bad_run = False
        self.last_raw: Intent | None = None
        self.last_intent: Intent | None = None
        self.last_frame: TactileFrame | None = None
        self.decoder.reset()

    # -- Controller protocol ----------------------------------------------------
    def start(self) -> None:
        """Begin accepting frames; velocity starts at zero."""
        self._reset_state()
        self._started = True

    def stop(self) -> None:
        """Stop; later polls return zero."""
        self._started = False
        self._halt()

    def poll(self, now: float) -> Velocity:
        """The velocity wanted at ``now`` (s, the same clock as the frames' stamps)."""
        if not self._started:
            return Velocity.ZERO
        if self._first_poll is None:
            self._first_poll = now
        last = self._first_poll if self._last_frame_t is None else self._last_frame_t
        if now - last > self.config.sensor_silence_s and not self._silent and self._fault is None:
            self._silent = True
            self._halt()
            self._events(
                "safety", reason="sensor_silent", detail=f"no valid tactile frame for {now - last:.3f} s"
            )
        self._check_grip(now)
        if self._silent or self._released or self._fault is not None:
            return Velocity.ZERO
        return Velocity(
            min(max(self._linear, 0.0), self.config.max_linear),
            min(max(self._angular, -self.config.max_angular), self.config.max_angular),
        )

    # -- inputs -----------------------------------------------------------------
    def feed(self, frame: TactileFrame) -> DecoderStep | None:
        """Take one frame; returns the decoder step it completed, if any.

        Frames are ignored before :meth:`start`; bad frames are dropped.
        """
        if not self._started:
            return None
        try:
            taxels = np.asarray(frame.taxels, dtype=np.float64)
            t = float(frame.t)
            ok = (
                taxels.shape == (11, 5)
                and math.isfinite(t)
                and bool(np.all(np.isfinite(taxels)))
                and (self._last_frame_t is None or t > self._last_frame_t)
            )
        except (TypeError, ValueError, AttributeError):
            ok = False
        if not ok:
            self._bad_frame(frame)
            return None
        self._in_bad_run = False
        frame = TactileFrame(t, taxels, frame.seq)
        self.last_frame = frame
        self._last_frame_t = t
        if self._silent or self._fault is not None:
            logger.info("tactile frames resumed at t=%.3f", t)
            self._silent = False
            self._fault = None
        self._track_grip(t, float(taxels.sum()))
        step = self.decoder.push(frame)
        if step is not None:
            self.last_raw, self.last_intent = step.raw, step.emitted
            self._events("intent", intent=step.emitted.value, raw=step.raw.value)
            if not self._released:
                self._apply(step.emitted)
        return step

    def fault(self, reason: str, detail: str = "") -> None:
        """A sensor error: halt, log a ``fault`` event; cleared by the next valid frame."""
        if self._fault is None:
            self._events("fault", reason=reason, detail=detail)
        self._fault = reason
        self._halt()

    # -- internals --------------------------------------------------------------
    def _bad_frame(self, frame: Any) -> None:
        self.bad_frames += 1
        if not self._in_bad_run:
            self._in_bad_run = True
            logger.warning("dropping bad tactile frame (non-finite, wrong shape or time not advancing)")

    def _apply(self, intent: Intent) -> None:
        c = self.config
        if intent is Intent.STOP:
            self._linear = self._angular = 0.0
        elif intent is Intent.SPEED_UP:
            self._linear = min(self._linear + c.speed_step, c.max_linear)
            self._angular = 0.0
        elif intent is Intent.TURN_LEFT:
            self._angular = min(c.turn_rate, c.max_angular)
        elif intent is Intent.TURN_RIGHT:
            self._angular = -min(c.turn_rate, c.max_angular)
        else:
            self._angular = 0.0

    def _halt(self) -> None:
        self._linear = self._angular = 0.0
        self.decoder.reset()

    def _track_grip(self, t: float, total: float) -> None:
        if total < self.grip_threshold:
            self._high_since = None
            if self._low_since is None:
                self._low_since = t
            self._check_grip(t)
            return
        if self._high_since is None:
            self._high_since = t
        if self._low_since is None or t - self._high_since >= self.config.grip_restore_s:
            self._low_since = None
            if self._released:
                logger.info("grip restored at t=%.3f (total pressure %.3g)", t, total)
                self._released = False
                self.decoder.reset()  # decode the new grip only, not the hand-off frames

    def _check_grip(self, now: float) -> None:
        if self._low_since is None or self._released:
            return
        if now - self._low_since > self.config.grip_release_s:
            self._released = True
            self._halt()
            self._events(
                "safety",
                reason="grip_released",
                detail=f"total pressure below {self.grip_threshold:g} for {now - self._low_since:.3f} s",
            )

    # -- what the experimenter console shows --------------------------------------
    @property
    def buffer(self) -> tuple[Intent, ...]:
        """The output filter's buffer of raw predictions, oldest first."""
        return self.decoder.output_filter.buffer

    @property
    def halted_reason(self) -> str | None:
        """Why the controller is holding zero ("grip_released", "sensor_silent", a fault), or None."""
        if self._fault is not None:
            return self._fault
        if self._silent:
            return "sensor_silent"
        if self._released:
            return "grip_released"
        return None


class LiveTactileController:
    """A :class:`TactileController` fed by a reader thread (for live sessions).

    Parameters
    ----------
    core : TactileController
    open_source : callable returning a TactileSource
        Opens the sensor (e.g. ``lambda: SerialTactileSensor(url, tare=...)``);
        called again to reconnect after an error.
    reconnect_s : float
        Wait between reconnection attempts, s.
    clock : Clock
        Must be the clock the source stamps frames with (monotonic by default).
    """

    name = "tactile"

    def __init__(
        self,
        core: TactileController,
        open_source: Callable[[], TactileSource],
        *,
        reconnect_s: float = 0.5,
        clock: Clock | None = None,
    ) -> None:
        self.core = core
        self._open_source = open_source
        self._reconnect_s = float(reconnect_s)
        self._clock = clock or MonotonicClock()
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._source: TactileSource | None = None

    def start(self) -> None:
        """Start the core and the reader thread."""
        with self._lock:
            self.core.start()
        self._stopping.clear()
        self._thread = threading.Thread(target=self._run, name="tactile-reader", daemon=True)
        self._thread.start()

    def poll(self, now: float) -> Velocity:
        with self._lock:
            return self.core.poll(now)

    def stop(self) -> None:
        """Stop the reader thread, close the source, zero the velocity."""
        self._stopping.set()  # the reader notices within one read (<= the source's timeout)
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            if self._thread.is_alive():
                logger.error("tactile reader thread did not stop within 2 s")
        with self._lock:
            self.core.stop()

    def snapshot(self) -> tuple[Intent | None, Intent | None, tuple[Intent, ...], TactileFrame | None]:
        """(last emitted intent, last raw prediction, filter buffer, last frame), consistently."""
        with self._lock:
            c = self.core
            return c.last_intent, c.last_raw, c.buffer, c.last_frame

    def _run(self) -> None:
        while not self._stopping.is_set():
            try:
                self._source = self._open_source()
                for frame in self._source:
                    if self._stopping.is_set():
                        break
                    with self._lock:
                        self.core.feed(frame)
            except SensorError as exc:
                if self._stopping.is_set():
                    break
                reason = "sensor_timeout" if isinstance(exc, TimeoutError) else "sensor_disconnected"
                logger.warning("tactile sensor error: %s", exc)
                with self._lock:
                    self.core.fault(reason, str(exc))
            except Exception as exc:  # a bug must stop the robot, not kill the thread silently
                logger.exception("tactile reader failed")
                with self._lock:
                    self.core.fault("decoder_error", repr(exc))
                break
            finally:
                if self._source is not None:
                    self._source.close()
                    self._source = None
            self._stopping.wait(self._reconnect_s)

