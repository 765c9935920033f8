"""The ``evidence`` filter: the decision rule's invariants (Hypothesis) and worked examples."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from interfaces.tactile.evidence import EvidenceFilter
from interfaces.tactile.output_filter import make_output_filter
from interfaces.types import INTENT_LABELS, Intent

L, R, S, X, N = Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP, Intent.STOP, Intent.NEUTRAL
MOTION = (L, R, S)
NONE_ONLY = np.array([0, 0, 0, 0, 0, 1.0])  # change classifier: nothing changed


def scores(
    hold: list[float] | NDArray[np.float64], change: list[float] | NDArray[np.float64] = NONE_ONLY
) -> NDArray[np.float64]:
    """One step's 11 scores: hold probabilities by label, change probabilities (4 commands, release, none)."""
    h = np.asarray(hold, dtype=float)
    c = np.asarray(change, dtype=float)
    return np.concatenate([h / h.sum(), c / c.sum()])


def held(intent: Intent, p: float = 0.9) -> list[float]:
    out = [(1 - p) / 4] * 5
    out[intent.label] = p
    return out


def changed_to(intent: Intent | None, p: float = 0.9) -> list[float]:
    """Change probabilities: most on ``intent`` (neutral = release), the rest on none."""
    out = [0.0] * 6
    out[4 if intent in (None, N) else intent.label] = p
    out[5] = 1 - p
    return out


unit_floats = st.floats(0.0, 1.0, allow_nan=False)
probability_vectors = st.lists(unit_floats, min_size=5, max_size=5).filter(lambda v: sum(v) > 1e-3)
change_vectors = st.lists(unit_floats, min_size=6, max_size=6).filter(lambda v: sum(v) > 1e-3)
steps = st.lists(st.tuples(probability_vectors, change_vectors), min_size=1, max_size=60)


# -- invariants ----------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(steps)
def test_an_emitted_command_always_has_the_belief_and_this_steps_support(seq: list) -> None:
    f = EvidenceFilter()
    previous = N
    for hold, change in seq:
        s = scores(hold, change)
        out = f.update(N, s)
        if out in MOTION:
            assert f.belief[out.label] >= (f.exit if out is previous else f.enter[out])
            assert s[out.label] >= f.veto  # this window does not clearly show something else
            if out is not previous:  # an onset: the hold classifier ranks it first among the motion commands
                assert all(s[out.label] >= f.support * s[m.label] for m in MOTION)
        if out is X:
            assert f.belief[X.label] >= f.enter[X]
        previous = out


@settings(max_examples=200, deadline=None)
@given(steps, st.sampled_from(MOTION))
def test_a_command_never_more_likely_than_neutral_is_never_emitted(seq: list, command: Intent) -> None:
    """At every step the scores favour neutral at least as much as ``command``: it never comes out."""
    f = EvidenceFilter()
    for hold, change in seq:
        hold = list(hold)
        change = list(change)
        hold[command.label] = min(hold[command.label], hold[N.label])
        change[command.label] = min(change[command.label], change[4])  # release counts for neutral
        assert f.update(N, scores(hold, change)) is not command
        assert f.belief[command.label] <= f.belief[N.label] + 1e-12


@settings(max_examples=200, deadline=None)
@given(steps, st.sampled_from(MOTION))
def test_stop_wins_ties(seq: list, command: Intent) -> None:
    """Scores that never tell stop from a command never emit the command; a passing stop always wins."""
    f = EvidenceFilter()
    for hold, change in seq:
        hold, change = list(hold), list(change)
        hold[command.label] = hold[X.label]
        change[command.label] = change[X.label]
        out = f.update(N, scores(hold, change))
        assert out is not command
        if f.belief[X.label] >= f.enter[X]:
            assert out is X


@settings(max_examples=100, deadline=None)
@given(st.lists(st.sampled_from(["nan", "short", "negative", "none"]), min_size=1, max_size=5))
def test_bad_scores_give_neutral_and_forget_the_belief(bad: list[str]) -> None:
    f = EvidenceFilter()
    for _ in range(30):
        f.update(L, scores(held(L), changed_to(L)))
    assert f.update(L, scores(held(L))) is L
    for kind in bad:
        s = {"nan": np.full(11, np.nan), "short": np.ones(5) / 5, "negative": -scores(held(L)), "none": None}[kind]
        assert f.update(L, s) is N
        np.testing.assert_allclose(f.belief, np.full(5, 0.2))


def test_nothing_happens_without_evidence() -> None:
    f = EvidenceFilter()
    uniform = scores([1, 1, 1, 1, 1])
    assert [f.update(N, uniform) for _ in range(100)] == [N] * 100


# -- worked examples -----------------------------------------------------------------


def test_a_change_moves_the_belief_at_once_and_a_steady_grasp_keeps_it() -> None:
    f = EvidenceFilter()
    for _ in range(5):
        f.update(N, scores(held(N)))
    first = [f.update(N, scores(held(L), changed_to(L))) for _ in range(3)]
    assert L in first  # two or three steps of a change to turn_left
    # now the hold classifier doubts (the press looks like neutral in absolute terms) and nothing changes:
    later = [f.update(N, scores(held(N, 0.6))) for _ in range(20)]  # belief stays above exit (0.8)
    assert later == [L] * 20


def test_without_a_change_the_hold_classifier_alone_moves_the_belief_slowly() -> None:
    f = EvidenceFilter()
    out = [f.update(N, scores(held(R, 0.9))) for _ in range(200)]
    first = out.index(R)
    assert 10 < first < 30  # more than a second of a steady, confident window (a change takes 2 or 3 steps)


def test_stop_needs_the_least_belief() -> None:
    f = EvidenceFilter()
    for _ in range(5):
        f.update(N, scores(held(N)))
    to_stop = [f.update(N, scores(held(X, 0.6), changed_to(X, 0.6))) for _ in range(20)]
    g = EvidenceFilter()
    for _ in range(5):
        g.update(N, scores(held(N)))
    to_speed = [g.update(N, scores(held(S, 0.6), changed_to(S, 0.6))) for _ in range(20)]
    first_stop = to_stop.index(X)
    assert first_stop <= 2
    assert S not in to_speed[: first_stop + 3]  # the same evidence for a motion command: not yet


def test_release_returns_to_neutral() -> None:
    f = EvidenceFilter()
    for _ in range(5):
        f.update(N, scores(held(L), changed_to(L)))
    assert f.update(N, scores(held(L))) is L
    out = [f.update(N, scores(held(N), changed_to(None))) for _ in range(3)]
    assert out[-1] is N


def test_veto_blocks_a_command_the_window_contradicts() -> None:
    f = EvidenceFilter()
    for _ in range(5):
        f.update(N, scores(held(L), changed_to(L)))
    hold = held(R, 0.99)  # turn_left's hold probability falls to 0.0025 < veto
    assert f.update(N, scores(hold)) is N


@settings(max_examples=200, deadline=None)
@given(steps, st.sampled_from(MOTION), st.sampled_from(MOTION))
def test_a_command_the_windows_rank_below_another_never_starts(seq: list, command: Intent, other: Intent) -> None:
    """However much the change classifier points at it, a command every window ranks below another never starts."""
    if command is other:
        return
    f = EvidenceFilter()
    for hold, change in seq:
        hold, change = list(hold), list(change)
        change[command.label] = 2.0 * max(change)  # the change classifier keeps pointing at it
        hold[command.label] = min(hold[command.label], 0.9 * hold[other.label])
        if hold[other.label] == 0.0:
            hold[other.label] = 0.1
            hold[command.label] = 0.0
        assert f.update(N, scores(hold, change)) is not command


def test_a_change_misread_as_speed_up_during_a_turn_does_not_move_the_robot() -> None:
    """The study's timeout: turn_right held, the change classifier says speed_up, the window still shows the turn."""
    f = EvidenceFilter()
    for _ in range(5):
        f.update(N, scores(held(R), changed_to(R)))
    assert f.update(N, scores(held(R))) is R
    misread = [f.update(N, scores(held(R, 0.6), changed_to(S, 0.95))) for _ in range(10)]
    assert S not in misread
    unchecked = EvidenceFilter(support=0.0)  # without the support rule the belief alone moves it
    for _ in range(5):
        unchecked.update(N, scores(held(R), changed_to(R)))
    assert S in [unchecked.update(N, scores(held(R, 0.6), changed_to(S, 0.95))) for _ in range(10)]


def test_a_command_already_emitted_needs_no_rank_to_go_on() -> None:
    f = EvidenceFilter()
    for _ in range(5):
        f.update(N, scores(held(L), changed_to(L)))
    doubtful = [0.1, 0.2, 0.1, 0.1, 0.5]  # turn_right ranks above turn_left now, turn_left above veto
    assert [f.update(N, scores(doubtful)) for _ in range(3)] == [L] * 3


def test_reset_forgets_the_belief_and_buffer() -> None:
    f = EvidenceFilter(length=3)
    for _ in range(5):
        f.update(L, scores(held(L), changed_to(L)))
    f.reset()
    assert f.buffer == ()
    np.testing.assert_allclose(f.belief, np.full(len(INTENT_LABELS), 0.2))


def test_parameters_are_checked_with_the_value_named() -> None:
    with pytest.raises(ValueError, match=r"enter.turn_left=0.4 must be in \(0.5, 1\]"):
        EvidenceFilter(enter={"turn_left": 0.4})
    with pytest.raises(ValueError, match="enter has key 'neutral'"):
        EvidenceFilter(enter={"neutral": 0.9})
    with pytest.raises(ValueError, match="steady_hazard=0.2, change_hazard=0.1"):
        EvidenceFilter(steady_hazard=0.2, change_hazard=0.1)
    with pytest.raises(ValueError, match="veto=1.0 must be in"):
        EvidenceFilter(veto=1.0)
    with pytest.raises(ValueError, match=r"support=-1 must be a number in \[0.0, 10.0\]"):
        EvidenceFilter(support=-1)
    with pytest.raises(ValueError, match="hold_weight=1.5 must be a number"):
        EvidenceFilter(hold_weight=1.5)
    with pytest.raises(ValueError, match="has no parameter 'alpha'"):
        make_output_filter("evidence", {"alpha": 0.2})


def test_registry_builds_it_with_the_display_buffer() -> None:
    f = make_output_filter("evidence", {"length": 4})
    assert isinstance(f, EvidenceFilter) and f.uses_scores and f.n_scores == 11
    for _ in range(6):
        f.update(L, scores(held(L)))
    assert f.buffer == (L, L, L, L)


def test_exit_keeps_a_command_through_doubtful_windows_but_not_forever() -> None:
    f = EvidenceFilter(exit=0.8)
    for _ in range(5):
        f.update(N, scores(held(L), changed_to(L)))
    out = [f.update(N, scores(held(N, 0.6))) for _ in range(100)]
    assert out[:20] == [L] * 20 and out[-1] is N
    strict = EvidenceFilter(exit=0.97)
    for _ in range(5):
        strict.update(N, scores(held(L), changed_to(L)))
    assert [strict.update(N, scores(held(N, 0.6))) for _ in range(20)].count(L) < 20
    with pytest.raises(ValueError, match=r"exit=0.99 must be in \(0, the smallest motion enter"):
        EvidenceFilter(exit=0.99)
