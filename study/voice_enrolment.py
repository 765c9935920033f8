"""The voice enrolment before a participant's voice trial: the saved one, a new one, or the fixed thresholds.

A session enrols the participant once (``[conditions.voice]``:
``enrolment_repeats`` takes per command) and saves the result in their
calibration folder; a later voice trial of the same participant reuses it. An
enrolment fails when too few of the takes are heard as prompted
(:func:`interfaces.voice.enrolment.fit_enrolment`). The experimenter may then
redo it, up to ``enrolment_attempts`` enrolments in all; after the last failure
the trial runs with the protocol's fixed thresholds, which is logged as a
warning, told to the experimenter, logged as the trial's ``voice_enrolment``
event (``thresholds_used = "fixed"``) and saved in place of the enrolment
(:class:`~interfaces.voice.enrolment.FixedThresholdsUsed`), so that the data
say which thresholds the participant's voice trial had, and a resumed session
keeps them.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

from interfaces.errors import RecognizerError
from interfaces.events import EventSink
from interfaces.types import Intent
from interfaces.voice.controller import VoiceConfig, offline_recognizer
from interfaces.voice.enrolment import VoiceEnrolment, record_enrolment
from interfaces.voice.fallback import FixedThresholdsUsed, enrol_with_retries, enrolment_from_dict
from study.calibration import save_voice_enrolment

__all__ = ["CaptureSource", "load_enrolment_outcome", "trial_enrolment"]

log = logging.getLogger(__name__)

#: ``capture_source(config)`` opens the microphone: a context yielding ``capture() -> AudioData``
#: (:func:`interfaces.voice.microphone_capture`).
CaptureSource = Callable[[VoiceConfig], AbstractContextManager[Callable[[], Any]]]


def load_enrolment_outcome(path: Path) -> VoiceEnrolment | FixedThresholdsUsed:
    """Read a saved enrolment, or the record that the fixed thresholds were used.

    Raises
    ------
    ValueError
        If it is not such a JSON file (the message names the file and the bad field).
    """
    try:
        return enrolment_from_dict(json.loads(path.read_text()))
    except (json.JSONDecodeError, ValueError) as exc:
        raise ValueError(f"{str(path)!r}: {exc}") from exc


def _record(config: VoiceConfig, capture_source: CaptureSource, ask: Callable[[str], str],
            sink: EventSink) -> VoiceEnrolment | FixedThresholdsUsed:
    """Enrol at the microphone, redoing a failed enrolment up to ``config.enrolment_attempts`` times in all."""
    recognizer = offline_recognizer(config)
    attempts = config.enrolment_attempts

    def prompt(command: Intent, take: int, repeats: int) -> None:
        phrase = command.value.replace("_", " ")
        ask(f"Voice enrolment: the participant says {phrase!r} ({take} of {repeats}). "
            "Press Enter, then let them speak ")

    def attempt() -> VoiceEnrolment:
        with capture_source(config) as capture:
            return record_enrolment(recognizer, capture, prompt, repeats=config.enrolment_repeats)

    def failed(number: int, exc: RecognizerError) -> None:
        sink("fault", reason="voice_enrolment_failed", detail=str(exc))
        log.error("voice enrolment attempt %d of %d: %s", number, attempts, exc)
        if number < attempts:
            ask(f"Press Enter to redo the voice enrolment (attempt {number + 1} of {attempts}) ")

    return enrol_with_retries(attempt, attempts=attempts, fixed=recognizer.fixed, on_failure=failed)


def trial_enrolment(
    config: VoiceConfig,
    path: Path | None,
    *,
    capture_source: CaptureSource,
    ask: Callable[[str], str],
    sink: EventSink,
) -> VoiceEnrolment | None:
    """The participant's enrolment for a voice trial, or None for the fixed thresholds.

    Parameters
    ----------
    config : VoiceConfig
        The voice condition's settings.
    path : Path or None
        Where the participant's enrolment is saved (``calib/voice-enrolment.json``):
        reused when it exists, written otherwise (None: not saved).
    capture_source : CaptureSource
        Opens the microphone.
    ask : callable
        Shows the experimenter a line and returns what they type.
    sink : EventSink
        Receives ``fault`` (``voice_enrolment_failed``) per failed attempt and
        one ``voice_enrolment`` event: ``thresholds_used`` (``"enrolment"`` or
        ``"fixed"``), the moving-command threshold, the confused commands and
        the takes (or the attempts).

    Returns
    -------
    VoiceEnrolment or None
        None when the protocol turns enrolment off, the engine is not the
        offline one, or every attempt failed.
    """
    if config.engine != "sphinx" or config.enrolment_repeats == 0:
        return None
    if path is not None and path.exists():
        outcome = load_enrolment_outcome(path)
        log.info("reusing the saved voice enrolment %s", path)
    else:
        outcome = _record(config, capture_source, ask, sink)
        if path is not None:
            save_voice_enrolment(outcome, path)
    if isinstance(outcome, VoiceEnrolment):
        sink("voice_enrolment", thresholds_used="enrolment", min_confidence_move=outcome.min_confidence_move,
             confused=sorted(c.value for c in outcome.confused), samples=len(outcome.samples))
        return outcome
    where = "" if path is None else f" (recorded in {path})"
    message = (f"the voice enrolment failed {outcome.attempts} times: the voice trial uses the fixed thresholds "
               f"(min_confidence_move = {outcome.thresholds.min_confidence_move:g}){where}")
    log.warning("%s", message)
    sink("voice_enrolment", thresholds_used="fixed", min_confidence_move=outcome.thresholds.min_confidence_move,
         confused=[], attempts=outcome.attempts)
    ask(f"Note: {message}. Press Enter to go on ")
    return None
