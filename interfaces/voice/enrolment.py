"""Per-participant voice enrolment: each command said a few times, thresholds fitted to the speaker.

The tactile condition is calibrated per participant; so is the voice condition.
Before the voice trial the participant says each command ``repeats`` times
(default 2). Each utterance is recognised as usual, and two things are fitted
from what the recogniser made of them:

- **The moving-command threshold.** A speaker whose accent the acoustic model
  fits poorly scores low on *every* command, and a fixed threshold rejects
  their commands; a speaker it fits well can afford a stricter threshold. The
  threshold becomes the lowest confidence among this speaker's moving commands
  that were heard as prompted, minus :data:`ENROLMENT_SLACK`, kept within
  [:data:`ENROLMENT_FLOOR`, :data:`ENROLMENT_CAP`].
- **Confusable commands.** A moving command that the recogniser heard when
  another command was prompted (say "turn right" for a prompted "turn left")
  is confusable *for this speaker*: it is then accepted only with a lead over
  the runner-up of at least :data:`CONFUSED_MIN_MARGIN` per frame. This is
  what keeps a wrong-way turn from being accepted.

``stop`` keeps the protocol's threshold (a missed stop is the unsafe error).
The constants were chosen on the development set (other voices and phrases
than the committed fixtures, ``make_fixtures.sh --dev``); see
``docs/joystick-voice.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from interfaces.errors import RecognizerError
from interfaces.types import Intent
from interfaces.voice.recognizer import Recognition, parse_command

__all__ = [
    "CONFUSED_MIN_MARGIN",
    "ENROLMENT_CAP",
    "ENROLMENT_FLOOR",
    "ENROLMENT_SLACK",
    "MIN_USABLE_SAMPLES",
    "EnrolmentSample",
    "VoiceEnrolment",
    "fit_enrolment",
    "record_enrolment",
]

#: Below the lowest enrolment confidence, per frame (pocketsphinx log units).
ENROLMENT_SLACK = 8.0
#: The threshold never goes below this (out-of-grammar speech scores down to here) ...
ENROLMENT_FLOOR = -40.0
#: ... nor above this.
ENROLMENT_CAP = -10.0
#: Least lead over the runner-up, per frame, for a command this speaker's enrolment confused.
CONFUSED_MIN_MARGIN = 5.0
#: Moving-command utterances that must be heard as prompted for a usable enrolment.
MIN_USABLE_SAMPLES = 3
_MOVING = (Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP)
_PROMPTED = (*_MOVING, Intent.STOP)


@dataclass(frozen=True, slots=True)
class EnrolmentSample:
    """One enrolment utterance.

    Attributes
    ----------
    prompted : Intent
        The command the participant was asked to say.
    heard : str
        The grammar pass's hypothesis ('' when none).
    confidence : float
        The recogniser's confidence (-inf when unscored).
    margin : float
        Lead over the runner-up command, per frame (inf with no rival).
    """

    prompted: Intent
    heard: str
    confidence: float
    margin: float

    @property
    def heard_as_prompted(self) -> bool:
        """True when the grammar pass heard the prompted command and scored it."""
        return parse_command(self.heard) is self.prompted and math.isfinite(self.confidence)


@dataclass(frozen=True, slots=True)
class VoiceEnrolment:
    """A participant's fitted voice thresholds.

    Attributes
    ----------
    min_confidence_move : float
        The threshold for turns and speed-up, fitted to this speaker.
    confused : frozenset of Intent
        Moving commands heard when another command was prompted.
    samples : tuple of EnrolmentSample
        What the enrolment heard, in order.
    """

    min_confidence_move: float
    confused: frozenset[Intent]
    samples: tuple[EnrolmentSample, ...]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (floats may be inf; see :func:`study.storage.to_json`)."""
        return {
            "min_confidence_move": self.min_confidence_move,
            "confused": sorted(c.value for c in self.confused),
            "constants": {"slack": ENROLMENT_SLACK, "floor": ENROLMENT_FLOOR, "cap": ENROLMENT_CAP,
                          "confused_min_margin": CONFUSED_MIN_MARGIN},
            "samples": [
                {"prompted": s.prompted.value, "heard": s.heard, "confidence": _num(s.confidence),
                 "margin": _num(s.margin)}
                for s in self.samples
            ],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> VoiceEnrolment:
        """Rebuild from :meth:`to_dict`'s output.

        Raises
        ------
        ValueError
            Naming the bad field and what was expected.
        """
        try:
            t = d["min_confidence_move"]
            if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
                raise ValueError(f"min_confidence_move = {t!r}: expected a finite number")
            confused = frozenset(Intent(c) for c in d["confused"])
            samples = tuple(
                EnrolmentSample(Intent(s["prompted"]), str(s["heard"]), float(s["confidence"]), float(s["margin"]))
                for s in d["samples"]
            )
        except KeyError as exc:
            raise ValueError(f"voice enrolment: missing field {exc.args[0]!r}") from exc
        except (TypeError, ValueError) as exc:
            raise ValueError(f"voice enrolment: {exc}") from exc
        return cls(float(t), confused, samples)


def _num(x: float) -> float | str:
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")


def fit_enrolment(results: Iterable[tuple[Intent, Recognition]]) -> VoiceEnrolment:
    """Fit a speaker's thresholds from their enrolment utterances.

    Parameters
    ----------
    results : iterable of (Intent, Recognition)
        Each prompted command and what the offline recogniser made of it.

    Raises
    ------
    RecognizerError
        If fewer than :data:`MIN_USABLE_SAMPLES` moving-command utterances were
        heard as prompted (the message lists what was heard): redo the
        enrolment, or check the microphone.
    ValueError
        If a prompted command is not one of the four.
    """
    samples = []
    for prompted, r in results:
        if prompted not in _PROMPTED:
            raise ValueError(f"prompted command {prompted!r}: expected one of {[p.value for p in _PROMPTED]}")
        conf = -math.inf if r.confidence is None else float(r.confidence)
        margin = math.inf if r.margin is None else float(r.margin)
        samples.append(EnrolmentSample(prompted, r.text, conf, margin))
    usable = [s.confidence for s in samples if s.prompted in _MOVING and s.heard_as_prompted]
    if len(usable) < MIN_USABLE_SAMPLES:
        heard = ", ".join(f"{s.prompted.value} -> {s.heard or 'nothing'!r}" for s in samples) or "no utterances"
        raise RecognizerError(
            f"voice enrolment: {len(usable)} moving-command utterances heard as prompted, expected at least "
            f"{MIN_USABLE_SAMPLES} ({heard}); redo the enrolment or check the microphone"
        )
    threshold = min(max(min(usable) - ENROLMENT_SLACK, ENROLMENT_FLOOR), ENROLMENT_CAP)
    confused = frozenset(
        heard for s in samples
        if (heard := parse_command(s.heard)) in _MOVING and heard is not s.prompted
    )
    return VoiceEnrolment(threshold, confused, tuple(samples))


def record_enrolment(
    recognizer: Any,
    capture: Callable[[], Any],
    prompt: Callable[[Intent, int, int], None],
    *,
    repeats: int = 2,
) -> VoiceEnrolment:
    """Prompt for each command ``repeats`` times, recognise what is said, and fit.

    Parameters
    ----------
    recognizer : SphinxCommandRecognizer
        Used with its current thresholds (they do not change the confidences).
    capture : callable
        Returns the next utterance as a SpeechRecognition ``AudioData``
        (:func:`interfaces.voice.controller.microphone_capture` in a session).
    prompt : callable
        ``prompt(command, take, repeats)`` asks the participant to say the
        command; it returns when they are about to speak.
    repeats : int
        Takes per command (>= 1).

    Raises
    ------
    RecognizerError
        See :func:`fit_enrolment`.
    """
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats = {repeats!r}: expected a whole number >= 1")
    results = []
    for command in _PROMPTED:
        for take in range(1, repeats + 1):
            prompt(command, take, repeats)
            results.append((command, recognizer.recognize_audio(capture())))
    return fit_enrolment(results)
