"""The live environment: a person, real devices and the pygame screens.

Used by ``tacnav session`` without ``--simulate-participant``. The robot is
any link (``sim`` in real time, ``dds``, ``ros2``); the tactile sensor is a
serial port URL (or ``sim``: a simulated grip held in neutral, for a dry run
of the screens); the joystick and the microphone are the real ones. The
experimenter console (``study.ui.console``) shows the trial and takes the keys
(SPACE = emergency stop); the participant sees the calibration prompts and
the questionnaire (``study.ui``). Briefings and interview notes go through the
terminal (``ask``).
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import queue
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from interfaces.clock import Clock, MonotonicClock
from interfaces.errors import SensorError
from interfaces.events import EventSink
from interfaces.types import Intent, RobotLink, TactileFrame, TactileSource
from study.calibration import CalibrationResult, run_calibration
from study.controllers import controller_kind
from study.devices import TrainedCalibration, TrialParts, TrialRequest
from study.errors import CalibrationError, RatingError, UsageError
from study.live import LiveView
from study.registry import StudyFolder
from study.storage import atomic_write
from study.tlx_pairs import PairChoice

if TYPE_CHECKING:
    from interfaces.tactile.serial_sensor import SerialTactileSensor, Tare

__all__ = ["ConsoleWindow", "LiveEnvironment", "ThreadedFeed", "with_console"]

log = logging.getLogger(__name__)


class _CaptureSources:
    """Opens the stream of each calibration capture (a redo opens another, after closing the one before).

    Parameters
    ----------
    open_source : callable
        ``open_source(intents)``: a stream for a capture of those intents (None: all).
    """

    def __init__(self, open_source: Callable[[Sequence[Intent] | None], TactileSource]) -> None:
        self._open = open_source
        self.last: TactileSource | None = None

    def __call__(self, intents: Sequence[Intent] | None) -> Iterator[TactileFrame]:
        self.close()  # a redo's capture: the previous one is over, release its port first
        self.last = self._open(intents)
        return iter(self.last)

    def dead_taxels(self) -> list[tuple[int, int]]:
        """The serial sensor's dead taxels, for the report (none for a simulated hand)."""
        from interfaces.tactile.serial_sensor import SerialTactileSensor

        return list(self.last.dead_taxels) if isinstance(self.last, SerialTactileSensor) else []

    def close(self) -> None:
        if self.last is not None:
            self.last.close()


def _ordinal(n: int) -> str:
    return {1: "first", 2: "second", 3: "third", 4: "fourth", 5: "fifth"}.get(n, f"{n}th")


class ThreadedFeed:
    """A :class:`~study.trial.FrameFeed` over a blocking tactile source, read by a thread.

    The thread puts each frame in a queue; a :class:`~interfaces.errors.SensorError`
    (unplugged, silent) ends it and is raised by the next :meth:`frames`, so the
    trial loop stops the robot, logs the fault and calls :meth:`reconnect`. Any
    other exception in the thread (a bug) is logged with its traceback and
    reported the same way, as a ``SensorError`` naming it.

    Parameters
    ----------
    open_source : callable
        Opens the sensor; called again by :meth:`reconnect`.
    """

    def __init__(self, open_source: Callable[[], TactileSource]) -> None:
        self._open = open_source
        self._queue: queue.SimpleQueue[TactileFrame | BaseException] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._source: TactileSource | None = None
        self._error: BaseException | None = None
        self._start()

    def _start(self) -> None:
        self._source = self._open()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="tactile-feed", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        assert self._source is not None
        try:
            for frame in self._source:
                if self._stop.is_set():
                    return
                self._queue.put(frame)
        except SensorError as exc:
            self._queue.put(exc)
        except Exception as exc:  # noqa: BLE001 - a reader bug must stop the robot and be logged, not end the thread quietly
            if self._stop.is_set():  # close() pulled the port from under a read: expected
                log.debug("tactile reader stopped while reading: %r", exc)
                return
            log.exception("tactile reader thread failed")
            self._queue.put(SensorError(f"tactile reader failed: {type(exc).__name__}: {exc}"))

    def frames(self, now: float) -> list[TactileFrame]:
        """The frames read since the last call; the reader's error once they are all handed out."""
        if self._error is not None:
            error, self._error = self._error, None
            raise error
        out: list[TactileFrame] = []
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return out
            if isinstance(item, BaseException):
                if not out:
                    raise item
                self._error = item  # the frames that came before it are recorded first
                return out
            out.append(item)

    def reconnect(self, now: float) -> bool:
        self.close()
        self._error = None
        try:
            self._start()
        except SensorError as exc:
            log.info("tactile sensor not back yet: %s", exc)
            return False
        return True

    def close(self) -> None:
        self._stop.set()
        if self._source is not None:
            self._source.close()
            self._source = None
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None


class ConsoleWindow(LiveView, Protocol):
    """The experimenter console of a trial (``study.ui.console.Console``): a live view that is closed after it."""

    def close(self) -> None: ...


def with_console(parts: TrialParts, console: ConsoleWindow) -> TrialParts:
    """``parts`` with the experimenter console, closed after the parts' own cleanup."""
    done = parts.cleanup

    def cleanup() -> None:
        if done is not None:
            done()
        console.close()

    parts.console = console
    parts.cleanup = cleanup
    return parts


class LiveEnvironment:
    """Real devices and screens for one participant.

    Parameters
    ----------
    protocol : study.protocol.Protocol
    robot : {"sim", "dds", "ros2"} or None
        The robot link for the trials (None: calibration only).
    sensor : str
        Serial port URL, or "sim".
    domain : int, optional
        DDS domain id (``dds``).
    fullscreen : bool
        Participant screens fill the display.
    ask : callable
        ``ask(prompt) -> str`` on the experimenter's terminal (default ``input``).
    dry_run : bool
        ``tacnav session --dry-run``: the data is marked dry-run and simulated
        (required whenever ``robot`` or ``sensor`` is ``"sim"``).
    """

    auto_phases = False
    pace = None

    def __init__(
        self,
        protocol: Any,
        *,
        robot: str | None,
        sensor: str,
        domain: int | None = None,
        fullscreen: bool = False,
        ask: Callable[[str], str] = input,
        dry_run: bool = False,
    ) -> None:
        self.protocol = protocol
        self.dry_run = dry_run
        self.robot = robot
        self.sensor = sensor
        self.domain = domain
        self.fullscreen = fullscreen
        self.ask = ask
        self.auto_phases = robot == "sim"  # the simulated room can tell; a real room is marked by keys
        # SDL reads this hint when its joystick subsystem starts: without it a joystick is ignored
        # whenever our window (console, questionnaire) does not have the keyboard focus.
        os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
        self._clock = MonotonicClock()
        self._tare: Tare | None = None

    @property
    def simulated_components(self) -> tuple[str, ...]:
        """The parts of the session that are simulated ("robot", "sensor")."""
        return tuple(name for name, part in (("robot", self.robot), ("sensor", self.sensor)) if part == "sim")

    @property
    def simulated(self) -> bool:
        """True for a dry run or when any part is simulated: the data is then marked simulated."""
        return self.dry_run or bool(self.simulated_components)

    def session_clock(self) -> Clock:
        return self._clock

    # -- tactile sensor -------------------------------------------------------
    def _open_sensor(self) -> TactileSource:
        if self.sensor == "sim":
            from interfaces.tactile.sim_source import SimulatedTactileSource
            from interfaces.tactile.skin import GripModel

            grip = GripModel.for_participant(0)
            return SimulatedTactileSource(grip, [(0.0, Intent.NEUTRAL)], 24 * 3600.0, realtime=True)
        return self._open_serial()

    def _open_serial(self) -> SerialTactileSensor:
        from interfaces.tactile.serial_sensor import SerialTactileSensor

        return SerialTactileSensor(self.sensor, tare=self._tare)

    def _calibration_source(self, intents: Sequence[Intent] | None) -> TactileSource:
        """A stream for one calibration capture: the sensor, or (``sim``) a hand that follows the prompts."""
        if self.sensor == "sim":  # in real time
            from study.participant_sim import SimulatedParticipant

            source: TactileSource = SimulatedParticipant(0, 0).calibration_source(
                self.protocol.calibration, intents, realtime=True
            )
            return source
        return self._open_serial()

    def _calibration_screen(self) -> Any:
        """The participant's calibration screen (a context manager)."""
        from study.ui.calibration_screen import CalibrationScreen

        return CalibrationScreen(fullscreen=self.fullscreen)

    def calibrate(self, pid: str, study: StudyFolder, paths: dict[str, Path], sink: EventSink) -> CalibrationResult:
        """Tare the sensor (not ``sim``), then run the calibration on the participant's screen."""
        if self.sensor != "sim":
            self.ask("Calibration: ask the participant to let go of the handle, then press Enter to tare ")
            sensor = self._open_serial()
            self._tare = sensor.record_tare()
            sensor.close()
            buf = io.BytesIO()
            np.savez(buf, baseline=self._tare.baseline, scale=self._tare.scale)
            atomic_write(paths["report"].with_name(f"sub-{pid}_calib-tare.npz"), buf.getvalue())
        sources = _CaptureSources(self._calibration_source)
        with self._calibration_screen() as screen:
            try:
                return run_calibration(sources, self.protocol.calibration, screen, paths, simulated=self.simulated,
                                       dry_run=self.dry_run, events=sink, dead_taxels=sources.dead_taxels)
            finally:
                sources.close()

    def _load_tare(self, calibration: TrainedCalibration) -> None:
        """The tare recorded at calibration (a resumed session did not record one)."""
        if self._tare is not None or self.sensor == "sim":
            return
        from interfaces.tactile.serial_sensor import Tare

        report = Path(calibration.paths["report"])
        tare_file = report.with_name(report.name.replace("report.json", "tare.npz"))
        if tare_file.exists():
            try:
                with np.load(tare_file) as data:
                    self._tare = Tare(baseline=data["baseline"], scale=data["scale"])
            except (OSError, ValueError, KeyError) as exc:
                raise CalibrationError(
                    f"tare file {tare_file} cannot be read as a tare ({type(exc).__name__}): expected the .npz of "
                    "'baseline' and 'scale' arrays that the calibration writes; calibrate the participant again"
                ) from exc

    def tactile_feed(self, calibration: TrainedCalibration) -> ThreadedFeed:
        """The tactile sensor (with the calibration's tare), read by a thread (:class:`~study.devices.LiveDevices`)."""
        self._load_tare(calibration)
        return ThreadedFeed(self._open_sensor)

    # -- trials -------------------------------------------------------------------
    def _open_link(self, condition: str, sink: EventSink) -> RobotLink:
        """The robot link for one trial (its safety gate takes the condition's limits)."""
        from interfaces.stretch import open_robot_link

        if self.robot is None:
            raise UsageError("this environment has no robot link (calibration only): cannot run a trial")
        kwargs: dict[str, Any] = {"clock": self._clock, "events": sink}
        if self.robot == "dds" and self.domain is not None:
            kwargs["domain"] = self.domain
        link: RobotLink = open_robot_link(self.robot, protocol=self.protocol.raw, condition=condition, **kwargs)
        return link

    def _console(self, condition: str) -> ConsoleWindow:
        """The experimenter console for one trial."""
        from study.ui.console import Console

        cond = self.protocol.condition(condition)
        return Console(
            self.protocol.raw["room"], max_linear=float(cond["max_linear"]), max_angular=float(cond["max_angular"]),
            phase_keys=dict(self.protocol.task.phase_keys), footprint=self.protocol.raw["robot"].get("footprint"),
            phases=self.protocol.task.phases,
        )

    def trial_clock(self) -> Clock:
        """Every trial runs on the session's monotonic clock."""
        return self._clock

    def trial(self, condition: str, clock: Clock, sink: EventSink, calibration: CalibrationResult) -> TrialParts:
        """The robot link, the condition's real controller and the experimenter console.

        If the controller cannot be built (a device missing, a bad tare file),
        the console and the link opened for the trial are closed (the link
        publishes zero and stops republishing) before the error propagates.
        """
        kind = controller_kind(self.protocol.condition(condition)["controller"])
        with contextlib.ExitStack() as opened:
            link = self._open_link(condition, sink)
            opened.callback(link.close)
            console = self._console(condition)
            opened.callback(console.close)
            parts = kind.live(TrialRequest(self.protocol, condition, clock, link, sink, calibration), self)
            opened.pop_all()  # built: the trial closes them
        return with_console(parts, console)

    def voice_enrolment(self, condition: str, calibration: TrainedCalibration, sink: EventSink) -> Any:
        """The participant's voice enrolment, or None for the fixed thresholds (:mod:`study.voice_enrolment`)."""
        from interfaces.voice import microphone_capture
        from study.voice_enrolment import trial_enrolment

        path = calibration.paths.get("voice_enrolment")
        return trial_enrolment(self.protocol.controller_config(condition), None if path is None else Path(path),
                               capture_source=microphone_capture, ask=self.ask, sink=sink)

    def brief(self, condition: str, index: int, total: int) -> None:
        self.ask(f"Condition {index} of {total}: {condition}. Brief the participant, place the robot at the start, "
                 "then press Enter to start the trial ")

    def questionnaire(self, condition: str, outcome: Mapping[str, Any]) -> dict[str, int]:
        from study.ui.questionnaire import QuestionnaireAborted, QuestionnaireWindow, import_ratings_csv

        q = self.protocol.questionnaire
        subtitle = f"Condition: {condition}"
        if "position" in outcome:  # after all trials the participant must know which one to rate
            subtitle += f" (the {_ordinal(int(outcome['position']))} of the {outcome['n_conditions']} you used)"
        try:
            with QuestionnaireWindow.from_spec(q, subtitle=subtitle, fullscreen=self.fullscreen) as window:
                return window.run()
        except QuestionnaireAborted:
            while True:  # paper forms: a checked CSV; a bad file is reported and asked for again
                path = self.ask(f"Questionnaire closed. Path of a CSV with the {condition} ratings (item,value): ")
                try:
                    return import_ratings_csv(Path(path.strip()), q.items, q.scale, q.step)
                except (RatingError, OSError) as exc:
                    log.error("%s", exc)
                    self.ask(f"{exc} -- press Enter to try again ")

    def tlx_pairs(self, condition: str, pairs: Sequence[tuple[str, str]]) -> list[PairChoice]:
        """The NASA-TLX comparisons on the participant's screen; closed: reopen, or record none."""
        from study.ui.pairwise import PairwiseAborted, PairwiseWindow

        subscales = self.protocol.questionnaire.tlx_subscales
        while True:
            try:
                with PairwiseWindow(subscales, pairs, subtitle=f"Condition: {condition}",
                                    fullscreen=self.fullscreen) as window:
                    return window.run()
            except PairwiseAborted as exc:
                log.error("%s", exc)
                answer = self.ask("Comparisons closed. Press Enter to show them again, or type 'none' if the "
                                  "participant declines (no weighted TLX for this condition): ")
                if answer.strip().lower() == "none":
                    return []

    def interview(self) -> str:
        lines = []
        first = self.ask("Interview notes (end with an empty line):\n")
        while first.strip():
            lines.append(first)
            first = self.ask("")
        return "\n".join(lines)
