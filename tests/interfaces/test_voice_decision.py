"""The voice decision rule, fixed and with an enrolment, on numbers worked by hand."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from interfaces.types import Intent
from interfaces.voice import Scores, TemplateMatch, Thresholds, decide
from interfaces.voice.decision import TemplateRule, personal_threshold

L, R, S, X = Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP, Intent.STOP
FIXED = Thresholds(min_confidence_move=-27.5, min_confidence_stop=-50.0, min_margin_move=10.0)


@dataclass(frozen=True)
class Personal:
    """A stand-in enrolment: the four attributes a decision reads."""

    min_confidence_move: float = -35.0
    confusable: frozenset = frozenset()
    confusable_min_margin: float = 15.0
    template_rule: TemplateRule = field(default_factory=TemplateRule)


def near(command: Intent, ratio: float = 0.3, relative: float = 1.0) -> TemplateMatch:
    return TemplateMatch(command, ratio, relative)


@pytest.mark.parametrize(
    ("scores", "expected"),
    [
        (Scores(L, -27.5, 10.0), L),          # both at the threshold: accepted
        (Scores(L, -27.6, 50.0), None),       # confidence just below
        (Scores(R, 0.0, 9.9), None),          # margin just below
        (Scores(S, 0.0, math.inf), S),        # no rival: infinite margin
        (Scores(X, -50.0, 0.0), X),           # stop: no margin check, its own threshold
        (Scores(X, -50.1, math.inf), None),
        (Scores(None, 10.0, math.inf), None),  # no complete command heard
    ],
)
def test_fixed_rule(scores: Scores, expected: Intent | None) -> None:
    assert decide(scores, FIXED) is expected


def test_participant_threshold_is_never_stricter_than_the_fixed_one() -> None:
    assert personal_threshold(FIXED, Personal(min_confidence_move=-10.0)) == -27.5
    assert personal_threshold(FIXED, Personal(min_confidence_move=-35.0)) == -35.0
    # an enrolment fitted stricter (an old file, or other fixed thresholds) still accepts what fixed accepts
    assert decide(Scores(L, -20.0, 12.0), FIXED, Personal(min_confidence_move=-10.0)) is L
    assert decide(Scores(L, -30.0, 12.0), FIXED, Personal(min_confidence_move=-35.0)) is L
    assert decide(Scores(L, -30.0, 12.0), FIXED) is None


def test_a_confusable_pair_needs_the_larger_margin_only_against_its_partner() -> None:
    personal = Personal(confusable=frozenset({frozenset({L, R})}))
    assert decide(Scores(L, 0.0, 12.0, runner_up=R), FIXED, personal) is None  # 12 < 15
    assert decide(Scores(L, 0.0, 15.0, runner_up=R), FIXED, personal) is L
    assert decide(Scores(L, 0.0, 12.0, runner_up=S), FIXED, personal) is L  # another runner-up: the fixed 10


def test_templates_that_contradict_veto_a_moving_command_but_never_a_stop() -> None:
    personal = Personal()
    confident = Scores(R, 0.0, 20.0, runner_up=L)
    assert decide(confident, FIXED, personal, near(R, ratio=0.9, relative=1.5)) is R  # not clear, but not against
    assert decide(confident, FIXED, personal, near(S, ratio=0.9, relative=1.0)) is None  # another command nearer
    assert decide(confident, FIXED, personal, near(R, ratio=0.3, relative=1.51)) is None  # unlike their takes
    assert decide(Scores(X, -10.0, math.inf), FIXED, personal, near(L, relative=9.0)) is X


def test_verified_templates_rescue_a_command_below_the_threshold_down_to_their_floor() -> None:
    personal = Personal()  # threshold -35, templates down to -60
    assert decide(Scores(S, -45.0, 2.0), FIXED, personal, near(S)) is S
    assert decide(Scores(S, -45.0, 2.0), FIXED, personal, near(S, ratio=0.71)) is None  # not clearly nearest
    assert decide(Scores(S, -45.0, 2.0), FIXED, personal, near(S, relative=1.6)) is None  # far from own takes
    assert decide(Scores(S, -60.1, 2.0), FIXED, personal, near(S)) is None  # pocketsphinx: not command-like
    assert decide(Scores(S, -45.0, 2.0), FIXED, personal, None) is None  # no templates: thresholds only
    assert decide(Scores(X, -55.0, math.inf), FIXED, personal, near(X)) is X  # a stop below its threshold


def test_templates_pick_the_runner_up_only_when_pocketsphinx_was_unsure_or_the_pair_is_confusable() -> None:
    heard_right = Scores(R, -5.0, 4.9, runner_up=L)  # a "turn left" heard as "turn right", by 4.9 per frame
    assert decide(heard_right, FIXED, Personal(), near(L)) is L
    sure = Scores(R, -5.0, 6.0, runner_up=L)
    assert decide(sure, FIXED, Personal(), near(L)) is None
    confusable = Personal(confusable=frozenset({frozenset({L, R})}))
    assert decide(sure, FIXED, confusable, near(L)) is L
    assert decide(Scores(R, -5.0, 4.9, runner_up=X), FIXED, Personal(), near(X)) is None  # never picks a stop


@pytest.mark.parametrize("name", ["min_confidence_move", "min_confidence_stop", "min_margin_move"])
def test_bad_threshold_is_named(name: str) -> None:
    with pytest.raises(ValueError, match=rf"{name} = nan: expected a finite number"):
        Thresholds(**{name: float("nan")})
