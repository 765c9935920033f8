"""The voice controller of the pilot study: four spoken commands drive the base.

The paper's behaviour (Section V-B): "turn left" / "turn right" stop the robot
and turn it 15 degrees in place; "speed up" adds 0.07 m/s, up to 0.14 m/s;
"stop" halts at once. Anything else does nothing but is logged with what was
heard. Turns are closed loop on the odometry yaw (the injected ``odometry``
callable) and give up after ``turn_timeout_s``; after a turn the robot stands
still until the next "speed up".

Utterances reach :meth:`VoiceController.handle_recognition` from the
microphone (SpeechRecognition's background listener, started by
:meth:`VoiceController.start` when ``microphone=True``) or from
:meth:`VoiceController.handle_text` (the simulated participant, or tests).
Both are thread-safe against :meth:`VoiceController.poll`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from interfaces.clock import Clock, MonotonicClock
from interfaces.config_table import check_table_keys
from interfaces.errors import RecognizerError
from interfaces.events import EventSink, null_sink
from interfaces.types import Intent, OdometrySample, Velocity
from interfaces.voice.commands import Recognition, parse_command
from interfaces.voice.enrolment import VoiceEnrolment
from interfaces.voice.recognizer import (
    DEFAULT_MIN_CONFIDENCE_MOVE,
    DEFAULT_MIN_CONFIDENCE_STOP,
    DEFAULT_MIN_MARGIN_MOVE,
    SphinxCommandRecognizer,
)

__all__ = ["ENGINES", "OnlineRecognizer", "VoiceConfig", "VoiceController", "microphone_capture", "offline_recognizer"]

log = logging.getLogger(__name__)

#: ``sphinx`` is offline and the default; the others are SpeechRecognition's
#: ``recognize_<engine>`` methods (online ones send audio to a service).
ENGINES = ("sphinx", "google", "whisper", "vosk")
_POSITIVE = ("max_linear", "max_angular", "turn_angle_deg", "turn_rate", "turn_timeout_s", "speed_step",
             "phrase_time_limit_s", "ambient_calibration_s")
_FINITE = ("min_confidence_move", "min_confidence_stop", "min_margin_move", "turn_tolerance_deg")


@dataclass(frozen=True, slots=True)
class VoiceConfig:
    """Parameters of the voice condition (``[conditions.voice]``).

    Attributes
    ----------
    max_linear : float
        Top forward speed, m/s (paper: 0.14).
    max_angular : float
        The condition's yaw-rate limit, rad/s (the safety gate's).
    turn_angle_deg : float
        Turn per "turn left" / "turn right", degrees (paper: 15).
    turn_rate : float
        Yaw rate while turning in place, rad/s.
    turn_timeout_s : float
        A turn that has not reached its angle after this long stops.
    turn_tolerance_deg : float
        A turn ends when it is within this of its angle, degrees.
    speed_step : float
        Added per "speed up", m/s (paper: 0.07).
    engine : str
        Recogniser for the microphone: ``sphinx`` (offline, default) or one of
        SpeechRecognition's online engines (:data:`ENGINES`).
    min_confidence_move, min_confidence_stop, min_margin_move : float
        Rejection thresholds of the offline recogniser (see
        :mod:`interfaces.voice.recognizer`).
    phrase_time_limit_s : float
        Longest phrase the microphone listener records, s.
    enrolment_repeats : int
        Times the participant says each command in the voice enrolment before
        the trial (:mod:`interfaces.voice.enrolment`); 0 keeps the fixed
        thresholds. Only the offline ``sphinx`` engine is enrolled.
    enrolment_attempts : int
        Enrolments tried before the voice trial falls back to the fixed
        thresholds (logged, and recorded where the enrolment would be saved).
    enrolment_templates : bool
        Also compare each utterance with the participant's enrolment takes
        (:mod:`interfaces.voice.templates`; needs ``enrolment_repeats >= 2``).
        False: the enrolment fits the threshold and confusable pairs only.
    ambient_calibration_s : float
        Ambient-noise calibration before listening, s.
    microphone_index : int or None
        PyAudio input device index (None: the default input).
    controller : str
        Always ``"voice"``.
    """

    max_linear: float = 0.14
    max_angular: float = 0.5
    turn_angle_deg: float = 15.0
    turn_rate: float = 0.3
    turn_timeout_s: float = 3.0
    turn_tolerance_deg: float = 0.5
    speed_step: float = 0.07
    engine: str = "sphinx"
    min_confidence_move: float = DEFAULT_MIN_CONFIDENCE_MOVE
    min_confidence_stop: float = DEFAULT_MIN_CONFIDENCE_STOP
    min_margin_move: float = DEFAULT_MIN_MARGIN_MOVE
    phrase_time_limit_s: float = 3.0
    ambient_calibration_s: float = 1.0
    microphone_index: int | None = None
    enrolment_repeats: int = 2
    enrolment_attempts: int = 3
    enrolment_templates: bool = True
    controller: str = "voice"

    @classmethod
    def from_mapping(cls, d: Mapping[str, Any]) -> VoiceConfig:
        """Build and validate from a ``[conditions.voice]`` table (missing keys: defaults).

        Raises
        ------
        ValueError
            Naming the bad key and value and what was expected.
        """
        check_table_keys(d, cls, "voice config")
        kwargs: dict[str, Any] = {}
        for key, value in d.items():
            number = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
            if key in _POSITIVE:
                if not (number and value > 0):
                    raise ValueError(f"{key} = {value!r}: expected a number > 0")
                value = float(value)
            elif key in _FINITE:
                if not number:
                    raise ValueError(f"{key} = {value!r}: expected a finite number")
                value = float(value)
            elif key == "engine" and value not in ENGINES:
                raise ValueError(f"engine = {value!r}: expected one of {list(ENGINES)}")
            elif key == "microphone_index" and value is not None and not (isinstance(value, int) and value >= 0):
                raise ValueError(f"microphone_index = {value!r}: expected a device index >= 0")
            elif key == "enrolment_repeats" and not (
                isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= 10
            ):
                raise ValueError(f"enrolment_repeats = {value!r}: expected a whole number 0..10")
            elif key == "enrolment_attempts" and not (
                isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= 10
            ):
                raise ValueError(f"enrolment_attempts = {value!r}: expected a whole number 1..10")
            elif key == "enrolment_templates" and not isinstance(value, bool):
                raise ValueError(f"enrolment_templates = {value!r}: expected true or false")
            elif key == "controller" and value != "voice":
                raise ValueError(f"controller = {value!r}: expected 'voice'")
            kwargs[key] = value
        config = cls(**kwargs)
        if config.speed_step > config.max_linear:
            raise ValueError(f"speed_step = {config.speed_step!r}: expected at most max_linear = {config.max_linear!r}")
        if config.turn_rate > config.max_angular:
            raise ValueError(f"turn_rate = {config.turn_rate!r}: expected at most max_angular = {config.max_angular!r}")
        if config.turn_tolerance_deg >= config.turn_angle_deg:
            raise ValueError(
                f"turn_tolerance_deg = {config.turn_tolerance_deg!r}: expected less than "
                f"turn_angle_deg = {config.turn_angle_deg!r}"
            )
        return config


class OnlineRecognizer:
    """One of SpeechRecognition's other engines (``recognize_<engine>``); never the default.

    The transcript is mapped with :func:`parse_command` (exactly one of the
    four phrases), so free speech is rejected; these engines give no confidence.
    """

    def __init__(self, engine: str) -> None:
        if engine not in ENGINES or engine == "sphinx":
            raise ValueError(f"engine = {engine!r}: expected one of {list(ENGINES[1:])}")
        import speech_recognition as sr

        self.engine = engine
        self._sr = sr
        self._recognizer = sr.Recognizer()

    def recognize_audio(self, audio: Any) -> Recognition:
        import time

        t0 = time.perf_counter()
        try:
            text = getattr(self._recognizer, f"recognize_{self.engine}")(audio)
        except self._sr.UnknownValueError:
            text = ""
        except self._sr.RequestError as exc:
            raise RecognizerError(f"speech engine {self.engine!r} failed: {exc}") from exc
        text = text if isinstance(text, str) else str(text)
        return Recognition(text, parse_command(text), None, "", time.perf_counter() - t0)


def offline_recognizer(config: VoiceConfig, enrolment: VoiceEnrolment | None = None) -> SphinxCommandRecognizer:
    """The offline recogniser with the config's thresholds (and a participant's enrolment, if given).

    With ``enrolment_templates = false`` the enrolment's templates are not used.
    """
    if enrolment is not None and not config.enrolment_templates:
        enrolment = dataclasses.replace(enrolment, templates={})
    return SphinxCommandRecognizer(
        min_confidence_move=config.min_confidence_move, min_confidence_stop=config.min_confidence_stop,
        min_margin_move=config.min_margin_move, enrolment=enrolment,
    )


def _calibrated_microphone(config: VoiceConfig) -> tuple[Any, Any]:
    """(Microphone, Recognizer): the recogniser's energy threshold calibrated to the room's noise.

    Raises
    ------
    RecognizerError
        If PyAudio or an input device is missing.
    """
    import speech_recognition as sr

    listener = sr.Recognizer()
    try:
        mic = sr.Microphone(device_index=config.microphone_index, sample_rate=16000)
        with mic as source:
            listener.adjust_for_ambient_noise(source, duration=config.ambient_calibration_s)
    except (AttributeError, OSError) as exc:  # AttributeError: PyAudio missing
        raise RecognizerError(f"cannot open the microphone (needs PyAudio and an input device): {exc}") from exc
    return mic, listener


@contextmanager
def microphone_capture(config: VoiceConfig) -> Iterator[Callable[[], Any]]:
    """The microphone, calibrated to the room's noise: yields ``capture() -> AudioData``, one phrase per call.

    Raises
    ------
    RecognizerError
        If PyAudio or an input device is missing.
    """
    mic, listener = _calibrated_microphone(config)
    with mic as source:
        yield lambda: listener.listen(source, phrase_time_limit=config.phrase_time_limit_s)


def _wrap(angle: float) -> float:
    """Angle wrapped to (-pi, pi], rad."""
    return math.atan2(math.sin(angle), math.cos(angle))


@dataclass
class _Turn:
    direction: float  # +1 left, -1 right
    start_yaw: float
    started: float
    command: Intent


class VoiceController:
    """Spoken commands -> velocity, polled by the trial loop (the ``Controller`` protocol).

    Parameters
    ----------
    config : VoiceConfig
    odometry : callable returning OdometrySample or None
        The latest odometry (e.g. ``link.latest_odometry``); turns are closed
        loop on its yaw.
    events : EventSink
        Receives ``voice_heard`` (``text``, ``command`` or None, ``confidence``,
        ``engine``), ``input`` (``text``, ``command``, ``source``) and ``fault``
        (``voice_turn_timeout``, ``no_odometry``, ``recognizer_error``).
    clock : Clock
        Time stamps for utterances from the microphone thread.
    microphone : bool
        Listen on the microphone between :meth:`start` and :meth:`stop`
        (needs PyAudio and a sound card); False for text input only.
    recognizer : object or None
        Anything with ``recognize_audio(AudioData) -> Recognition``; default
        built from ``config.engine`` at :meth:`start`.
    enrolment : VoiceEnrolment or None
        The participant's fitted thresholds, for the default offline recogniser.
    """

    def __init__(
        self,
        config: VoiceConfig,
        *,
        odometry: Callable[[], OdometrySample | None],
        events: EventSink = null_sink,
        clock: Clock | None = None,
        microphone: bool = False,
        recognizer: Any = None,
        enrolment: VoiceEnrolment | None = None,
    ) -> None:
        self.config = config
        self.enrolment = enrolment
        self.odometry = odometry
        self.events = events
        self.clock = clock or MonotonicClock()
        self.microphone = microphone
        self.recognizer = recognizer
        self._lock = threading.Lock()
        self._speed = 0.0
        self._turn: _Turn | None = None
        self._running = False
        self._stop_listening: Callable[..., Any] | None = None

    # -- input -------------------------------------------------------------
    def handle_text(self, text: str, now: float) -> Intent | None:
        """Act on a transcript (the simulated participant "speaks" here).

        Returns the command acted on, or None (logged, nothing done).
        """
        return self.handle_recognition(Recognition(text, parse_command(text), None), now, engine="text")

    def handle_recognition(self, result: Recognition, now: float, *, engine: str | None = None) -> Intent | None:
        """Log a recognition result and act on its command (None: nothing happens)."""
        command = result.command
        scored = result.confidence is not None and math.isfinite(result.confidence)
        confidence = round(result.confidence, 2) if scored and result.confidence is not None else None
        self.events("voice_heard", text=result.text, command=None if command is None else command.value,
                    confidence=confidence, engine=engine or self.config.engine)
        self.events("input", text=result.text, command=None if command is None else command.value, source="voice")
        if command is None:
            log.info("voice: %r is not a command; ignored", result.text)
            return None
        with self._lock:
            if command is Intent.STOP:
                self._speed, self._turn = 0.0, None
            elif command is Intent.SPEED_UP:
                self._turn = None
                self._speed = min(self._speed + self.config.speed_step, self.config.max_linear)
            else:
                odom = self.odometry()
                self._speed = 0.0
                if odom is None:
                    self._turn = None
                    self.events("fault", reason="no_odometry",
                                detail=f"cannot turn for {command.value}: no odometry yet")
                    return command
                direction = 1.0 if command is Intent.TURN_LEFT else -1.0
                self._turn = _Turn(direction, odom.yaw, now, command)
        return command

    def _on_audio(self, _recognizer: Any, audio: Any) -> None:
        """SpeechRecognition background-listener callback (its own thread)."""
        try:
            result = self.recognizer.recognize_audio(audio)
        except Exception as exc:  # noqa: BLE001  (a failing engine must not kill the listener)
            self.events("fault", reason="recognizer_error", detail=str(exc))
            log.warning("voice recognition failed: %s", exc)
            return
        self.handle_recognition(result, self.clock.now())

    # -- Controller protocol ----------------------------------------------
    def start(self) -> None:
        """Reset to standing still; with ``microphone=True`` calibrate and start listening.

        Raises
        ------
        RecognizerError
            If the recogniser or the microphone (PyAudio) is not available.
        """
        with self._lock:
            self._speed, self._turn = 0.0, None
            self._running = True
        if not self.microphone:
            return
        if self.recognizer is None:
            self.recognizer = (
                offline_recognizer(self.config, self.enrolment)
                if self.config.engine == "sphinx"
                else OnlineRecognizer(self.config.engine)
            )
        mic, listener = _calibrated_microphone(self.config)
        log.info("voice: listening (energy threshold %.0f after calibration)", listener.energy_threshold)
        self._stop_listening = listener.listen_in_background(
            mic, self._on_audio, phrase_time_limit=self.config.phrase_time_limit_s
        )

    def poll(self, now: float) -> Velocity:
        """The velocity wanted now: turning in place, driving straight, or still."""
        with self._lock:
            if not self._running:
                return Velocity.ZERO
            turn = self._turn
            if turn is None:
                return Velocity(self._speed, 0.0)
            odom = self.odometry()
            turned = 0.0 if odom is None else turn.direction * _wrap(odom.yaw - turn.start_yaw) + 0.0  # no -0.0
            goal = math.radians(self.config.turn_angle_deg - self.config.turn_tolerance_deg)
            if turned >= goal:
                self._turn = None
                return Velocity.ZERO
            if now - turn.started > self.config.turn_timeout_s:
                self._turn = None
                self.events("fault", reason="voice_turn_timeout",
                            detail=f"{turn.command.value}: turned {math.degrees(turned):.1f} of "
                                   f"{self.config.turn_angle_deg:g} deg in {self.config.turn_timeout_s:g} s")
                return Velocity.ZERO
            return Velocity(0.0, turn.direction * self.config.turn_rate)

    def stop(self) -> None:
        """Stop listening; later polls return zero."""
        with self._lock:
            self._running = False
            self._speed, self._turn = 0.0, None
        if self._stop_listening is not None:
            self._stop_listening(wait_for_stop=False)
            self._stop_listening = None

    @property
    def turning(self) -> bool:
        """True while an in-place turn is under way."""
        return self._turn is not None
