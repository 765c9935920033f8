from __future__ import annotations

import itertools
from collections import Counter

import pytest

from study.counterbalance import balanced_latin_square, condition_order, participant_count_warning

C3 = ("voice", "joystick", "tactile")


def test_three_conditions_give_all_six_orders() -> None:
    rows = balanced_latin_square(C3)
    assert sorted(rows) == sorted(itertools.permutations(C3))


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_balanced_positions_and_carryover(n: int) -> None:
    conds = [f"c{i}" for i in range(n)]
    rows = balanced_latin_square(conds)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for pos in range(n):  # each condition equally often in each position
        assert len(set(Counter(r[pos] for r in rows).values())) == 1
    pairs = Counter((r[i], r[i + 1]) for r in rows for i in range(n - 1))
    assert len(pairs) == n * (n - 1) and len(set(pairs.values())) == 1  # each ordered pair equally often


def test_order_cycles_by_participant_index() -> None:
    assert condition_order(C3, 0) == condition_order(C3, 6) == C3
    assert len({condition_order(C3, k) for k in range(6)}) == 6
    with pytest.raises(ValueError, match="-1"):
        condition_order(C3, -1)


def test_warning_when_not_a_multiple_of_six() -> None:
    assert participant_count_warning(C3, 6) is None
    assert participant_count_warning(C3, 12) is None
    msg = participant_count_warning(C3, 5)
    assert msg is not None and "multiple of 6" in msg
