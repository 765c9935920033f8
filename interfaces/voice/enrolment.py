"""Per-participant voice enrolment: each command said a few times, the recogniser fitted to the speaker.

The tactile condition is calibrated per participant; so is the voice condition.
Before the voice trial the participant says each command ``repeats`` times
(default 2). The acoustic model is first adapted to the speaker from the takes
(a global MLLR mean transform, :mod:`interfaces.voice.adaptation`), each take is
recognised with the adapted model, and four things are kept:

- **The transform**, with which the recogniser decodes this speaker first
  (:class:`~interfaces.voice.recognizer.SphinxCommandRecognizer`).

- **The moving-command threshold, never stricter than the fixed one.** A
  speaker whose accent the acoustic model fits poorly scores low on every
  command. The threshold is a lower prediction bound for this speaker's next
  command: the median of their turn and speed-up takes that were heard as
  prompted, minus a slack that grows with the uncertainty of an estimate from
  so few takes (Student's t at :data:`COVERAGE`, with a spread that pools the
  takes' robust spread with :data:`PRIOR_SPREAD` at weight
  :data:`PRIOR_WEIGHT`), kept at or above :data:`ENROLMENT_FLOOR`, and never
  above the fixed threshold: takes recorded in one sitting score higher than
  the same speaker's later, noisier or faster commands, so they are no reason
  to be stricter.
- **Confusable pairs.** Two commands are confusable for this speaker when a
  take of one was heard as the other, or heard as prompted with the other
  within :data:`NEAR_MISS_MARGIN` per frame (a near miss). When the heard
  command and its runner-up are such a pair, the command needs a margin of
  :data:`CONFUSABLE_MIN_MARGIN`, which the enrolment carries.
- **The takes themselves, as templates** (:mod:`interfaces.voice.templates`):
  with two or more takes of a command, an utterance is compared with the
  participant's own takes (:mod:`interfaces.voice.decision`).

``stop`` keeps the fixed threshold. Every constant was chosen on the
development set (``tests/fixtures/voice/make_sets.py dev``), none on the
committed or held-out sets; see ``docs/joystick-voice.md``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from interfaces.errors import RecognizerError
from interfaces.types import Intent
from interfaces.voice.adaptation import MllrTransform
from interfaces.voice.commands import Recognition, parse_command
from interfaces.voice.decision import MOVING, TemplateMatch, TemplateRule, Thresholds
from interfaces.voice.templates import Spectrum, pair_distance, spectrum, template_distances

__all__ = [
    "CONFUSABLE_MIN_MARGIN",
    "COVERAGE",
    "ENROLMENT_FLOOR",
    "MIN_USABLE_SAMPLES",
    "NEAR_MISS_MARGIN",
    "PRIOR_SPREAD",
    "PRIOR_WEIGHT",
    "EnrolmentSample",
    "PcmRecognizer",
    "VoiceEnrolment",
    "enrol_pcm",
    "fit_enrolment",
    "record_enrolment",
]

#: One-sided coverage of the prediction bound for the speaker's next command.
COVERAGE = 0.95
#: Spread of a speaker's command confidences assumed before their takes are seen (per frame) ...
PRIOR_SPREAD = 8.0
#: ... and the weight of that assumption, in takes.
PRIOR_WEIGHT = 4.0
#: The threshold never goes below this (out-of-grammar speech scores down to here).
ENROLMENT_FLOOR = -40.0
#: A take heard as prompted with the runner-up this close (per frame) is a near miss.
NEAR_MISS_MARGIN = 5.0
#: Least lead over the runner-up, per frame, between two commands this speaker's enrolment found confusable.
CONFUSABLE_MIN_MARGIN = 15.0
#: Moving-command takes that must be heard as prompted for a usable enrolment.
MIN_USABLE_SAMPLES = 3
_PROMPTED = (Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP, Intent.STOP)
FORMAT = 2  # enrolment file format; 1 (threshold and confused commands only) is still read
FIXED_THRESHOLDS = "fixed"  # the ``thresholds_used`` of a file recording that the enrolment failed


class PcmRecognizer(Protocol):
    """What the enrolment needs of a recogniser (:class:`~interfaces.voice.recognizer.SphinxCommandRecognizer`)."""

    @property
    def fixed(self) -> Thresholds: ...

    def measure_pcm(self, pcm: bytes, transform: MllrTransform | None = None) -> Recognition:
        """Recognise one utterance of 16 kHz mono 16-bit PCM with the model adapted by ``transform``."""
        ...

    def speaker_transform(self, takes: Sequence[tuple[Intent, bytes]]) -> MllrTransform | None:
        """The model's adaptation to the speaker of these takes (None: none could be estimated)."""
        ...


@dataclass(frozen=True, slots=True)
class EnrolmentSample:
    """One enrolment take.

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
    runner_up : Intent or None
        The runner-up command in the n-best list.
    """

    prompted: Intent
    heard: str
    confidence: float
    margin: float
    runner_up: Intent | None = None

    @property
    def heard_as_prompted(self) -> bool:
        """True when the grammar pass heard the prompted command and scored it."""
        return parse_command(self.heard) is self.prompted and math.isfinite(self.confidence)


@dataclass(frozen=True, slots=True)
class VoiceEnrolment:
    """A participant's fitted voice recogniser settings (satisfies :class:`~interfaces.voice.decision.PersonalRule`).

    Attributes
    ----------
    min_confidence_move : float
        The moving-command threshold fitted to this speaker (at most the fixed
        one it was fitted with; a recogniser also never uses it stricter than its own).
    confusable : frozenset of frozenset of Intent
        Pairs of commands this speaker's takes confused or nearly confused.
    samples : tuple of EnrolmentSample
        What the enrolment heard, in order.
    templates : mapping of Intent to tuple of Spectrum
        The takes of each command (empty: no template comparison).
    take_distance : float
        The mean distance between two takes of the same command (inf: unknown).
    confusable_min_margin : float
        Least margin between the two commands of a confusable pair.
    template_rule : TemplateRule
        When the templates verify a command.
    mllr : MllrTransform or None
        The acoustic model's adaptation to this speaker, estimated from their
        takes (:mod:`interfaces.voice.adaptation`; None: the unadapted model).
    """

    min_confidence_move: float
    confusable: frozenset[frozenset[Intent]]
    samples: tuple[EnrolmentSample, ...]
    templates: Mapping[Intent, tuple[Spectrum, ...]] = field(default_factory=dict)
    take_distance: float = math.inf
    confusable_min_margin: float = CONFUSABLE_MIN_MARGIN
    template_rule: TemplateRule = field(default_factory=TemplateRule)
    mllr: MllrTransform | None = None

    @property
    def confused(self) -> frozenset[Intent]:
        """The moving commands in a confusable pair (they may need the larger margin)."""
        return frozenset(c for pair in self.confusable for c in pair if c in MOVING)

    def match(self, pcm: bytes) -> TemplateMatch | None:
        """How an utterance compares with the templates (None without templates)."""
        if len(self.templates) < 2 or not math.isfinite(self.take_distance):
            return None
        try:
            distances = template_distances(spectrum(pcm), self.templates)
        except ValueError:  # too short, or digital silence
            return None
        ranked = sorted(distances, key=distances.__getitem__)
        nearest, second = distances[ranked[0]], distances[ranked[1]]
        return TemplateMatch(ranked[0], nearest / second if second > 0 else 1.0, nearest / self.take_distance)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (floats may be inf; see :func:`study.storage.to_json`)."""
        return {
            "format": FORMAT,
            "thresholds_used": "enrolment",
            "min_confidence_move": self.min_confidence_move,
            "confusable": sorted(sorted(c.value for c in pair) for pair in self.confusable),
            "confused": sorted(c.value for c in self.confused),
            "take_distance": _num(self.take_distance),
            "mllr": None if self.mllr is None else {"matrices": self.mllr.matrices, "offsets": self.mllr.offsets},
            "constants": {"coverage": COVERAGE, "prior_spread": PRIOR_SPREAD, "prior_weight": PRIOR_WEIGHT,
                          "floor": ENROLMENT_FLOOR, "near_miss_margin": NEAR_MISS_MARGIN,
                          "confusable_min_margin": self.confusable_min_margin,
                          "template_rule": {"max_ratio": self.template_rule.max_ratio,
                                            "max_relative": self.template_rule.max_relative,
                                            "min_confidence": self.template_rule.min_confidence,
                                            "unsure_margin": self.template_rule.unsure_margin}},
            "samples": [
                {"prompted": s.prompted.value, "heard": s.heard, "confidence": _num(s.confidence),
                 "margin": _num(s.margin), "runner_up": None if s.runner_up is None else s.runner_up.value}
                for s in self.samples
            ],
            "templates": {c.value: [_spectrum_to_dict(s) for s in takes] for c, takes in self.templates.items()},
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> VoiceEnrolment:
        """Rebuild from :meth:`to_dict`'s output (or a format-1 file: threshold and confused commands only).

        Raises
        ------
        ValueError
            Naming the bad field and what was expected.
        """
        if d.get("thresholds_used") == FIXED_THRESHOLDS:
            raise ValueError(f"voice enrolment: the file records that the enrolment failed {d.get('attempts')} "
                             "times and the fixed thresholds were used; it holds no enrolment")
        try:
            t = d["min_confidence_move"]
            if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
                raise ValueError(f"min_confidence_move = {t!r}: expected a finite number")
            samples = tuple(
                EnrolmentSample(Intent(s["prompted"]), str(s["heard"]), float(s["confidence"]), float(s["margin"]),
                                None if s.get("runner_up") is None else Intent(s["runner_up"]))
                for s in d["samples"]
            )
            if "confusable" in d:
                confusable = frozenset(frozenset(Intent(c) for c in pair) for pair in d["confusable"])
            else:  # format 1: a confused command needed the larger margin whatever its runner-up
                confusable = frozenset(frozenset({Intent(c), other}) for c in d["confused"]
                                       for other in _PROMPTED if other is not Intent(c))
            constants = d.get("constants", {})
            rule = TemplateRule(**constants.get("template_rule", {}))
            templates = {Intent(c): tuple(_spectrum_from_dict(s) for s in takes)
                         for c, takes in d.get("templates", {}).items()}
            mllr = d.get("mllr")
            transform = None if mllr is None else MllrTransform.from_arrays(np.asarray(mllr["matrices"]),
                                                                            np.asarray(mllr["offsets"]))
            return cls(float(t), confusable, samples, templates, float(d.get("take_distance", math.inf)),
                       float(constants.get("confusable_min_margin", CONFUSABLE_MIN_MARGIN)), rule, transform)
        except KeyError as exc:
            raise ValueError(f"voice enrolment: missing field {exc.args[0]!r}") from exc
        except (TypeError, ValueError) as exc:
            raise ValueError(f"voice enrolment: {exc}") from exc


def _num(x: float) -> float | str:
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")


def _spectrum_to_dict(s: Spectrum) -> dict[str, Any]:
    power_db, floor_db = s.to_db()
    return {"power_db": power_db.tolist(), "floor_db": floor_db.tolist()}


def _spectrum_from_dict(d: Mapping[str, Any]) -> Spectrum:
    power_db = np.asarray(d["power_db"], dtype=np.float64)
    floor_db = np.asarray(d["floor_db"], dtype=np.float64)
    if power_db.ndim != 2 or floor_db.shape != (power_db.shape[1],):
        raise ValueError(f"template of shape {power_db.shape} with floor {floor_db.shape}: "
                         "expected (frames, bands), (bands,)")
    return Spectrum.from_db(power_db, floor_db)


def prediction_bound(confidences: Sequence[float]) -> float:
    """Lower :data:`COVERAGE` prediction bound for one more of these confidences.

    ``median - t(COVERAGE, PRIOR_WEIGHT + n - 1) * s * sqrt(1 + 1/n)``, where
    ``s`` pools the takes' robust spread (1.4826 x median absolute deviation)
    with :data:`PRIOR_SPREAD`: fewer takes, wider bound.
    """
    from scipy.stats import t as student_t

    c = np.asarray(confidences, dtype=np.float64)
    n = len(c)
    centre = float(np.median(c))
    spread = 1.4826 * float(np.median(np.abs(c - centre)))
    dof = PRIOR_WEIGHT + n - 1
    pooled = math.sqrt((PRIOR_WEIGHT * PRIOR_SPREAD**2 + (n - 1) * spread**2) / dof)
    return centre - float(student_t.ppf(COVERAGE, dof)) * pooled * math.sqrt(1.0 + 1.0 / n)


def _confusable_pairs(samples: Iterable[EnrolmentSample]) -> frozenset[frozenset[Intent]]:
    pairs = set()
    for s in samples:
        heard = parse_command(s.heard)
        if heard is not None and heard is not s.prompted:
            pairs.add(frozenset({heard, s.prompted}))
        elif s.heard_as_prompted and s.runner_up is not None and s.margin < NEAR_MISS_MARGIN:
            pairs.add(frozenset({s.prompted, s.runner_up}))
    return frozenset(pairs)


def _templates(takes: Iterable[tuple[Intent, bytes]]) -> tuple[dict[Intent, tuple[Spectrum, ...]], float]:
    """Each command's take spectra, and the mean distance between two takes of one command."""
    by_command: dict[Intent, list[Spectrum]] = {}
    for command, pcm in takes:
        try:
            by_command.setdefault(command, []).append(spectrum(pcm))
        except ValueError:  # an empty or silent take is no template
            continue
    within = [pair_distance(a, b) for spectra in by_command.values() for a, b in itertools.combinations(spectra, 2)]
    if len(by_command) < 2 or not within:
        return {}, math.inf
    return {c: tuple(s) for c, s in by_command.items()}, float(np.mean(within))


def fit_enrolment(
    takes: Iterable[tuple[Intent, Recognition, bytes | None]], fixed: Thresholds | None = None,
    mllr: MllrTransform | None = None,
) -> VoiceEnrolment:
    """Fit a speaker's settings from their enrolment takes.

    Parameters
    ----------
    takes : iterable of (Intent, Recognition, bytes or None)
        Each prompted command, what the offline recogniser made of it, and the
        take's 16 kHz mono 16-bit PCM (None: no template for it).
    fixed : Thresholds or None
        The recogniser's fixed thresholds (default: the defaults); the fitted
        threshold is never above its ``min_confidence_move``.
    mllr : MllrTransform or None
        The model's adaptation the takes were recognised with (kept in the enrolment).

    Raises
    ------
    RecognizerError
        If fewer than :data:`MIN_USABLE_SAMPLES` moving-command takes were
        heard as prompted (the message lists what was heard): redo the
        enrolment, or check the microphone.
    ValueError
        If a prompted command is not one of the four.
    """
    fixed = fixed or Thresholds()
    samples, audio = [], []
    for prompted, r, pcm in takes:
        if prompted not in _PROMPTED:
            raise ValueError(f"prompted command {prompted!r}: expected one of {[p.value for p in _PROMPTED]}")
        conf = -math.inf if r.confidence is None else float(r.confidence)
        margin = math.inf if r.margin is None else float(r.margin)
        samples.append(EnrolmentSample(prompted, r.text, conf, margin, r.runner_up))
        if pcm is not None:
            audio.append((prompted, pcm))
    usable = [s.confidence for s in samples if s.prompted in MOVING and s.heard_as_prompted]
    if len(usable) < MIN_USABLE_SAMPLES:
        heard = ", ".join(f"{s.prompted.value} -> {s.heard or 'nothing'!r}" for s in samples) or "no utterances"
        raise RecognizerError(
            f"voice enrolment: {len(usable)} moving-command utterances heard as prompted, expected at least "
            f"{MIN_USABLE_SAMPLES} ({heard}); redo the enrolment or check the microphone"
        )
    threshold = min(fixed.min_confidence_move, max(ENROLMENT_FLOOR, prediction_bound(usable)))
    templates, take_distance = _templates(audio)
    return VoiceEnrolment(threshold, _confusable_pairs(samples), tuple(samples), templates, take_distance, mllr=mllr)


def enrol_pcm(recognizer: PcmRecognizer, takes: Iterable[tuple[Intent, bytes]], *,
              adapt: bool = True) -> VoiceEnrolment:
    """Adapt the model to the speaker of these (prompted command, PCM) takes, recognise them with it, and fit.

    ``adapt``: estimate the participant's MLLR transform from the takes
    (:mod:`interfaces.voice.adaptation`) and recognise the takes with the
    adapted model; False: the unadapted model, no transform. Raises as
    :func:`fit_enrolment`.
    """
    takes = list(takes)
    transform = recognizer.speaker_transform(takes) if adapt else None
    return fit_enrolment(((c, recognizer.measure_pcm(pcm, transform), pcm) for c, pcm in takes),
                         recognizer.fixed, transform)


def record_enrolment(
    recognizer: PcmRecognizer,
    capture: Callable[[], Any],
    prompt: Callable[[Intent, int, int], None],
    *,
    repeats: int = 2,
) -> VoiceEnrolment:
    """Prompt for each command ``repeats`` times, recognise what is said, and fit.

    Parameters
    ----------
    recognizer : PcmRecognizer
        A :class:`~interfaces.voice.recognizer.SphinxCommandRecognizer`, used
        with its fixed thresholds (an enrolment applied to it does not
        change the confidences).
    capture : callable
        Returns the next utterance as a SpeechRecognition ``AudioData``
        (:func:`interfaces.voice.controller.microphone_capture` in a session).
    prompt : callable
        ``prompt(command, take, repeats)`` asks the participant to say the
        command; it returns when they are about to speak.
    repeats : int
        Takes per command (>= 1; the templates need >= 2).

    Raises
    ------
    RecognizerError
        See :func:`fit_enrolment`.
    """
    from interfaces.voice.audio import SAMPLE_RATE_HZ

    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats = {repeats!r}: expected a whole number >= 1")
    takes = []
    for command in _PROMPTED:
        for take in range(1, repeats + 1):
            prompt(command, take, repeats)
            takes.append((command, capture().get_raw_data(convert_rate=SAMPLE_RATE_HZ, convert_width=2)))
    return enrol_pcm(recognizer, takes)
