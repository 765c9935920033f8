"""What the responsive model is trained on: sub-windows, change examples, their features."""

from __future__ import annotations

import numpy as np
import pytest

from interfaces.tactile.stream_training import (
    CHANGE_LABELS,
    RecentWindow,
    TransitionFeatures,
    change_examples,
    hold_subwindows,
    pairwise_margins,
    press_frames,
)


def recordings(n_per: int = 3, frames: int = 45) -> tuple[np.ndarray, np.ndarray]:
    """Recordings whose frame k of recording i is i * 1000 + k everywhere (so slices are recognisable)."""
    y = np.repeat(np.arange(5), n_per)
    X = np.empty((len(y), frames, 11, 5))
    for i in range(len(y)):
        X[i] = (i * 1000 + np.arange(frames))[:, None, None]
    return X, y


def test_hold_subwindows_are_exact_slices_ending_from_the_last_frame_back() -> None:
    X, y = recordings()
    W, labels, groups = hold_subwindows(X, y, samples=9, first_end=15, hop=6)
    ends = [45, 39, 33, 27, 21, 15]
    assert W.shape == (len(y) * len(ends), 9, 11, 5)
    for k, (w, label, g) in enumerate(zip(W, labels, groups, strict=True)):
        end = ends[k % len(ends)]
        np.testing.assert_array_equal(w[:, 0, 0], g * 1000 + np.arange(end - 9, end))
        assert label == y[g]


def test_hold_subwindows_take_a_first_end_per_recording() -> None:
    X, y = recordings(n_per=1)
    _, _, groups = hold_subwindows(X, y, samples=9, first_end=[45, 40, 33, 15, 9], hop=6)
    np.testing.assert_array_equal(np.bincount(groups), [1, 1, 3, 6, 7])


def ramps(onsets: list[int], frames: int = 45, rise: int = 6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Command recordings whose one taxel rises linearly from 0 to 1 over ``rise`` frames from each onset."""
    X = np.zeros((len(onsets), frames, 11, 5))
    for i, onset in enumerate(onsets):
        X[i, :, 3, 2] = np.clip((np.arange(frames) - onset) / rise, 0.0, 1.0)
    return X, np.zeros(len(onsets), dtype=np.int64), np.zeros((len(onsets), 18, 11, 5))


def test_press_frames_find_where_each_press_is_half_formed() -> None:
    X, y, before = ramps([5, 12, 30])
    # half formed 3 frames into a 6-frame rise: frame onset + 3 (0-based), reported 1-based
    np.testing.assert_array_equal(press_frames(X, y, before, recent=9), [9, 16, 34])


def test_press_frames_give_zero_for_neutral_and_for_no_press() -> None:
    X, y, before = ramps([5, 5, 5])
    y[1] = 4  # neutral: no press expected
    X[2] *= 0.1  # a press far smaller than the median one: not seen
    np.testing.assert_array_equal(press_frames(X, y, before, recent=9), [9, 0, 0])


def test_hold_subwindows_refuse_recordings_too_short() -> None:
    X, y = recordings(frames=8)
    with pytest.raises(ValueError, match=r"T >= 9"):
        hold_subwindows(X, y, samples=9, first_end=15, hop=6)


def test_change_examples_compose_the_documented_windows() -> None:
    X, y = recordings(n_per=2)
    before = X[:, :18] - 500.0  # a recognisable lead-in
    W, labels, groups = change_examples(X, y, before, recent=9, rng=np.random.default_rng(0), per_pair=2)
    assert W.shape[1:] == (27, 11, 5)
    names = [CHANGE_LABELS[k] for k in labels]
    # per recording: steady (none); neutral adds one more none, commands an onset and a release
    n_commands = int(np.sum(y != 4))
    assert names.count("none") == len(y) + int(np.sum(y == 4))
    assert names.count("release") == n_commands
    assert len(labels) == len(y) + len(y) + n_commands + 12 * 2  # + switches: 12 ordered pairs x 2
    first = W[0]  # recording 0 (turn_left): its steady example (the last 18 frames + the last 9) comes first
    np.testing.assert_array_equal(first[:18, 0, 0], np.arange(27, 45))
    np.testing.assert_array_equal(first[18:, 0, 0], np.arange(36, 45))
    onset = W[1]
    np.testing.assert_array_equal(onset[:18], before[0])
    assert labels[1] == 0 and groups[1] == 0
    release = W[2]
    press = X[0, -9:].mean(axis=0) - before[0].mean(axis=0)
    np.testing.assert_allclose(release[18:], X[0, -9:] - press)


def test_a_switch_rolls_the_other_press_onto_the_first_hand() -> None:
    X = np.zeros((2, 45, 11, 5))
    y = np.array([0, 1])
    before = np.zeros((2, 18, 11, 5))
    before[0, :, 2, :] = 1.0  # hand of recording 0 at row 2, of recording 1 at row 5: shift 8 (= -3)
    before[1, :, 5, :] = 1.0
    X[0, :, 2, :] = 1.0
    X[0, :, 7, 0] = 2.0  # recording 0's press (turn_left) at row 7
    X[1, :, 5, :] = 1.0
    X[1, :, 9, 4] = 3.0  # recording 1's press (turn_right) at row 9 -> row 6 on hand 0
    W, labels, groups = change_examples(X, y, before, recent=9, rng=np.random.default_rng(0), per_pair=1)
    # the switch turn_left -> turn_right is built on recording 0 and labelled turn_right (1)
    (k,) = np.flatnonzero((labels == 1) & (groups == 0))
    after = W[k, 18:].mean(axis=0)
    assert after[7, 0] == pytest.approx(0.0)  # turn_left's press taken away
    assert after[6, 4] == pytest.approx(3.0)  # turn_right's press, rolled from row 9 to row 6
    assert after[2, 0] == pytest.approx(1.0)  # on recording 0's hand


def test_change_examples_check_the_before_frames() -> None:
    X, y = recordings()
    with pytest.raises(ValueError, match=r"before must have shape \(15, R >= 1, 11, 5\)"):
        change_examples(X, y, X[:3, :18], recent=9, rng=np.random.default_rng(0))


def test_transition_features_by_hand() -> None:
    w = np.zeros((1, 12, 11, 5))
    w[0, :3, 1, 1] = 2.0  # before: 2 at (1, 1)
    w[0, 3:, 4, 4] = 1.0  # after: 1 at (4, 4)
    f = TransitionFeatures(recent=9, reference=3).fit(w).transform(w)
    assert f.shape == (1, 3, 11, 5)
    assert f[0, 0, 4, 4] == 1.0 and f[0, 1, 1, 1] == 2.0 and f[0, 2, 4, 4] == 1.0
    assert f[0, 0].sum() == 1.0 and f[0, 1].sum() == 2.0


def test_recent_window_takes_the_end() -> None:
    X, _ = recordings()
    out = RecentWindow(9).fit(X).transform(X)
    np.testing.assert_array_equal(out, X[:, -9:])
    with pytest.raises(ValueError, match="T >= 9"):
        RecentWindow(9).fit(X).transform(X[:, :5])


def test_pairwise_margins_by_hand() -> None:
    # three classes, pairs (0,1), (0,2), (1,2): class 0 beats 1 by 2 and 2 by 0.5; 1 beats 2 by 1
    m = pairwise_margins(np.array([[2.0, 0.5, 1.0]]), 3)
    np.testing.assert_allclose(m, [[0.5, -2.0, -1.0]])
