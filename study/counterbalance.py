"""Counterbalancing: a balanced Latin square (Williams design) over the conditions.

For ``n`` conditions the square has ``n`` rows when ``n`` is even and ``2n``
rows (the square and its mirror) when ``n`` is odd, so that every condition
appears equally often in every position and follows every other condition
equally often. For the pilot's three conditions that is six orders; a new
participant gets the row the fewest active (not withdrawn) participants use,
the lowest such row on a tie (:func:`next_row`). Without withdrawals that is
row ``k mod 6`` for the ``k``-th participant (0-based); a withdrawn
participant's row goes to the next registration, so the design stays
balanced. A study should recruit in multiples of six.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["balanced_latin_square", "condition_order", "next_row", "participant_count_warning", "row_usage"]


def balanced_latin_square(conditions: Sequence[str]) -> list[tuple[str, ...]]:
    """All rows of the balanced Latin square over ``conditions``.

    Row 0 is ``c0, c1, c(n-1), c2, c(n-2), ...``; row ``i`` adds ``i`` (mod n)
    to each index; for odd ``n`` the reversed rows follow.

    Returns
    -------
    list of tuple of str
        ``n`` rows (even ``n``) or ``2n`` rows (odd ``n``), each a permutation.
    """
    n = len(conditions)
    if n == 0 or len(set(conditions)) != n:
        raise ValueError(f"conditions {list(conditions)!r}: expected a non-empty list of distinct names")
    first, lo, hi = [0], 1, n - 1
    while len(first) < n:
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [tuple(conditions[(j + i) % n] for j in first) for i in range(n)]
    if n % 2 and n > 1:
        rows += [tuple(reversed(row)) for row in rows]
    return rows


def condition_order(conditions: Sequence[str], order_index: int) -> tuple[str, ...]:
    """The condition order of the participant enrolled ``order_index``-th (0-based)."""
    if isinstance(order_index, bool) or not isinstance(order_index, int) or order_index < 0:
        raise ValueError(f"participant order index {order_index!r}: expected an integer >= 0")
    rows = balanced_latin_square(conditions)
    return rows[order_index % len(rows)]


def row_usage(conditions: Sequence[str], orders: Sequence[Sequence[str]]) -> list[int]:
    """How many of ``orders`` (the active participants' condition orders) use each row of the square.

    Raises
    ------
    ValueError
        If an order is not a row of the square (naming it).
    """
    rows = balanced_latin_square(conditions)
    counts = [0] * len(rows)
    for order in orders:
        try:
            counts[rows.index(tuple(order))] += 1
        except ValueError:
            raise ValueError(f"condition order {list(order)!r} is not a row of the balanced Latin square") from None
    return counts


def next_row(conditions: Sequence[str], orders: Sequence[Sequence[str]]) -> tuple[int, tuple[str, ...]]:
    """The row (index, order) for the next participant: the least-used one, the lowest on a tie.

    Parameters
    ----------
    orders : sequence of sequence of str
        The condition orders of the participants who count (active ones:
        a withdrawn participant's row is free again).
    """
    counts = row_usage(conditions, orders)
    index = counts.index(min(counts))
    return index, balanced_latin_square(conditions)[index]


def participant_count_warning(conditions: Sequence[str], n_participants: int) -> str | None:
    """A sentence to show when ``n_participants`` does not fill whole squares, else None."""
    k = len(balanced_latin_square(conditions))
    if n_participants % k == 0 and n_participants > 0:
        return None
    return (
        f"{n_participants} participant(s) is not a multiple of {k}: the balanced Latin square over "
        f"{len(conditions)} conditions has {k} orders, so the orders are not equally used; "
        f"recruit in multiples of {k}"
    )
