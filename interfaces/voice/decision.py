"""Whether an utterance is accepted as a command: the fixed rule, and the rule with a participant's enrolment.

Pure functions of what the recogniser measured (:class:`Scores`), with
numbers that can be worked by hand. pocketsphinx gives the grammar pass's
hypothesis, its *confidence* (score against a free phone loop, per speech
frame), its *margin* (lead over the runner-up command, per frame) and that
runner-up. With an enrolment, the participant's own takes add a
:class:`TemplateMatch`: which command's takes the utterance is nearest to.

**Fixed** (no enrolment): ``stop`` at ``confidence >= min_confidence_stop``
(a false stop is safe, a missed one is not); a moving command at
``confidence >= min_confidence_move`` and ``margin >= min_margin_move``.

**With an enrolment** (:func:`decide`), which can only be stricter than the
fixed rule where the participant's own takes show a confusion:

1. ``stop`` as fixed, or when the templates verify it (below).
2. A moving command the templates *contradict* is rejected: another
   command's takes are nearer (a confusion the participant's takes show), or
   the utterance is further from the participant's takes of it than
   :attr:`TemplateRule.max_relative` times their own take-to-take distance
   (it is unlike anything they said for that command).
3. Otherwise it is accepted at the participant's threshold, which is never
   stricter than the fixed one (:func:`personal_threshold`), with the fixed
   margin, or the enrolment's larger margin when it and its runner-up are a
   pair the enrolment found confusable.
4. Failing that, it is accepted when the templates *verify* it: nearest, at
   most :attr:`TemplateRule.max_ratio` of the next command's distance, and
   within :attr:`TemplateRule.max_relative` times the participant's own
   take-to-take distance, with a confidence of at least
   :attr:`TemplateRule.min_confidence` (pocketsphinx still has to have heard a
   command-like utterance). The templates may also pick pocketsphinx's
   runner-up when pocketsphinx was unsure between the two (margin below
   :attr:`TemplateRule.unsure_margin`) or the enrolment found the pair
   confusable: this is what mends the "turn left" heard as "turn right" of
   some accents.
"""

from __future__ import annotations

import math
from collections.abc import Set
from dataclasses import dataclass
from typing import Protocol

from interfaces.types import Intent
from interfaces.voice.adaptation import MllrTransform

__all__ = [
    "MOVING",
    "Enrolled",
    "PersonalRule",
    "Scores",
    "TemplateMatch",
    "TemplateRule",
    "Thresholds",
    "decide",
    "decide_fixed",
    "personal_threshold",
]

MOVING = frozenset({Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP})


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} = {value!r}: expected a finite number")
    return float(value)


@dataclass(frozen=True, slots=True)
class Thresholds:
    """The fixed rejection thresholds (``[conditions.voice]``), pocketsphinx log units per frame.

    Defaults chosen on the development set (docs/joystick-voice.md).
    """

    min_confidence_move: float = -27.5
    min_confidence_stop: float = -50.0
    min_margin_move: float = 10.0

    def __post_init__(self) -> None:
        for name in ("min_confidence_move", "min_confidence_stop", "min_margin_move"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))


@dataclass(frozen=True, slots=True)
class Scores:
    """What the offline recogniser measured for one utterance.

    Attributes
    ----------
    heard : Intent or None
        The grammar pass's hypothesis as a command (None: no complete command).
    confidence : float
        Per-frame score against the phone loop (-inf when unscored).
    margin : float
        Per-frame lead over the runner-up command (inf with no rival).
    runner_up : Intent or None
        The best other command in the n-best list.
    """

    heard: Intent | None
    confidence: float
    margin: float
    runner_up: Intent | None = None


@dataclass(frozen=True, slots=True)
class TemplateMatch:
    """How the utterance compares with the participant's enrolment takes.

    Attributes
    ----------
    nearest : Intent
        The command whose takes are nearest.
    ratio : float
        Nearest distance over the next command's nearest distance (0..1).
    relative : float
        Nearest distance over the participant's own take-to-take distance.
    """

    nearest: Intent
    ratio: float
    relative: float


@dataclass(frozen=True, slots=True)
class TemplateRule:
    """How the participant's templates judge a command (chosen on the development set).

    Attributes
    ----------
    max_ratio : float
        A verified command's takes are at most this fraction of the next command's distance.
    max_relative : float
        A moving command further than this times the participant's take-to-take
        distance from their takes of it is vetoed; a verified one is within it.
    min_confidence : float
        Least pocketsphinx confidence for a command the templates verify.
    unsure_margin : float
        Below this margin pocketsphinx is unsure between its hypothesis and the runner-up.
    """

    max_ratio: float = 0.7
    max_relative: float = 1.5
    min_confidence: float = -60.0
    unsure_margin: float = 5.0

    def verifies(self, match: TemplateMatch | None, command: Intent | None) -> bool:
        """True when the templates clearly name ``command``."""
        return (
            match is not None and command is not None and match.nearest is command
            and match.ratio <= self.max_ratio and match.relative <= self.max_relative
        )


class PersonalRule(Protocol):
    """What an enrolment contributes to a decision (:class:`~interfaces.voice.enrolment.VoiceEnrolment`)."""

    @property
    def min_confidence_move(self) -> float: ...
    @property
    def confusable(self) -> Set[frozenset[Intent]]: ...
    @property
    def confusable_min_margin(self) -> float: ...
    @property
    def template_rule(self) -> TemplateRule: ...


class Enrolled(PersonalRule, Protocol):
    """A participant's enrolment as the recogniser uses it: the rule, the model adapted to them, their takes."""

    @property
    def mllr(self) -> MllrTransform | None:
        """The acoustic model's adaptation to the participant (None: the unadapted model)."""
        ...

    def match(self, pcm: bytes) -> TemplateMatch | None:
        """How an utterance (16 kHz mono 16-bit PCM) compares with the participant's takes (None: no templates)."""
        ...


def decide_fixed(scores: Scores, fixed: Thresholds) -> Intent | None:
    """The command accepted with the fixed thresholds, or None."""
    if scores.heard is Intent.STOP:
        return Intent.STOP if scores.confidence >= fixed.min_confidence_stop else None
    if scores.heard in MOVING and scores.confidence >= fixed.min_confidence_move \
            and scores.margin >= fixed.min_margin_move:
        return scores.heard
    return None


def personal_threshold(fixed: Thresholds, personal: PersonalRule) -> float:
    """The participant's moving-command threshold: theirs, but never stricter than the fixed one."""
    return min(fixed.min_confidence_move, personal.min_confidence_move)


def required_margin(fixed: Thresholds, personal: PersonalRule | None, scores: Scores) -> float:
    """Least margin the heard moving command needs: larger when it and its runner-up are a confusable pair."""
    if personal is not None and scores.heard is not None and scores.runner_up is not None \
            and frozenset({scores.heard, scores.runner_up}) in personal.confusable:
        return max(fixed.min_margin_move, personal.confusable_min_margin)
    return fixed.min_margin_move


def decide(scores: Scores, fixed: Thresholds, personal: PersonalRule | None = None,
           match: TemplateMatch | None = None) -> Intent | None:
    """The command accepted, or None (see the module docstring for the rule)."""
    if personal is None:
        return decide_fixed(scores, fixed)
    rule = personal.template_rule
    heard, confidence = scores.heard, scores.confidence
    rescue_ok = confidence >= rule.min_confidence
    if heard is Intent.STOP:
        accepted = confidence >= fixed.min_confidence_stop or (rescue_ok and rule.verifies(match, heard))
        return heard if accepted else None
    if heard not in MOVING:
        return None
    contradicted = match is not None and (match.nearest is not heard or match.relative > rule.max_relative)
    if not contradicted and confidence >= personal_threshold(fixed, personal) \
            and scores.margin >= required_margin(fixed, personal, scores):
        return heard
    if rescue_ok and rule.verifies(match, heard):
        return heard
    runner_up = scores.runner_up
    pair = runner_up is not None and frozenset({heard, runner_up}) in personal.confusable
    if rescue_ok and runner_up in MOVING and (scores.margin < rule.unsure_margin or pair) \
            and rule.verifies(match, runner_up):
        return runner_up
    return None
