"""Output filters: the paper's unanimous buffer, ours, the registry."""

from __future__ import annotations

import numpy as np
import pytest

from interfaces.tactile.output_filter import (
    OUTPUT_FILTERS,
    AsymmetricFilter,
    HysteresisFilter,
    OutputFilter,
    UnanimousFilter,
    make_output_filter,
)
from interfaces.types import Intent

L, R, S, X, N = Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP, Intent.STOP, Intent.NEUTRAL


def run(f: OutputFilter, raws: list[Intent]) -> list[Intent]:
    return [f.update(r) for r in raws]


def test_unanimous_needs_all_seven() -> None:
    out = run(UnanimousFilter(7), [L] * 6 + [L, L, R, L] + [L] * 6)
    assert out[:6] == [N] * 6  # buffer not yet full
    assert out[6:8] == [L, L]  # seventh and eighth agreeing prediction
    assert out[8:15] == [N] * 7  # one dissent spoils seven steps
    assert out[15] == L


def test_unanimous_buffer_is_oldest_first_and_bounded() -> None:
    f = UnanimousFilter(3)
    run(f, [L, R, S, X])
    assert f.buffer == (R, S, X)
    f.reset()
    assert f.buffer == ()


def test_asymmetric_votes_per_intent() -> None:
    f = AsymmetricFilter(7, votes={"stop": 2, "turn_left": 3, "turn_right": 3, "speed_up": 7})
    assert run(f, [X, X]) == [N, X]
    assert run(f, [L, L, L, R]) == [N, N, L, N]
    assert run(f, [S] * 7) == [N] * 6 + [S]
    assert run(f, [N]) == [N]  # neutral always passes (votes default 7 would not matter: it is N either way)


def test_asymmetric_stop_is_faster_than_unanimous() -> None:
    raws = [S] * 10 + [X] * 10
    fast = run(AsymmetricFilter(), raws).index(X)
    slow = run(UnanimousFilter(), raws).index(X)
    assert fast == 13 and slow == 16  # 4 votes against 7


def test_asymmetric_rejects_votes_above_length() -> None:
    with pytest.raises(ValueError, match=r"votes.stop=9.*buffer length 7"):
        AsymmetricFilter(7, votes={"stop": 9})
    with pytest.raises(ValueError, match="'jump'"):
        AsymmetricFilter(7, votes={"jump": 2})


def test_hysteresis_enters_and_holds() -> None:
    f = HysteresisFilter(alpha=0.5, enter={"turn_left": 0.7}, exit=0.3)
    # one-hot steps: p_L = 0.5, 0.75 -> enters on the second
    assert run(f, [L, L]) == [N, L]
    # a dissenting step lowers p_L to 0.375: still held (>= exit)
    assert f.update(N) == L
    # another: 0.19 < exit -> released
    assert f.update(N) == N
    np.testing.assert_allclose(f.probabilities.sum(), 1.0)


def test_hysteresis_uses_scores_and_survives_nan() -> None:
    f = HysteresisFilter(alpha=1.0, enter={"stop": 0.5})
    scores = np.array([0.0, 0.0, 0.0, 5.0, 0.0])
    assert f.update(N, scores) == X
    assert f.update(X, np.full(5, np.nan)) == N  # a non-finite step counts as neutral


def test_registry_and_bad_names() -> None:
    assert set(OUTPUT_FILTERS) == {"unanimous", "asymmetric", "hysteresis", "evidence"}
    assert isinstance(make_output_filter("unanimous", {"length": 5}), UnanimousFilter)
    with pytest.raises(ValueError, match=r"'majority' is not one of \['asymmetric'"):
        make_output_filter("majority")
    with pytest.raises(ValueError, match="no parameter 'size'"):
        make_output_filter("unanimous", {"size": 3})
    with pytest.raises(ValueError, match=r"length=0"):
        make_output_filter("unanimous", {"length": 0})
