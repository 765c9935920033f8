"""The NASA-TLX pairwise comparisons as data: their order, their check and their file.

Every pair of the protocol's TLX subscales is shown once (15 for six) in an
order and with sides shuffled by a seed (participant and condition), so a
repeated run shows the same sequence. The answers are written atomically to
``sub-<ID>_cond-<c>_tlx-pairs.tsv``, one row per comparison in the order
shown (``docs/data-format.md``); ``analysis.tlx`` turns them into weights.
"""

from __future__ import annotations

import csv
import io
import itertools
import random
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

from study.errors import RatingError
from study.storage import atomic_write

__all__ = ["PAIR_COLUMNS", "PairChoice", "check_pairs", "pair_sequence", "write_pairs"]

PAIR_COLUMNS = ("participant_id", "condition", "position", "first", "second", "chosen", "simulated")


class PairChoice(NamedTuple):
    """One answered comparison: ``position`` (1-based, in the order shown), the pair as shown, the pick."""

    position: int
    first: str
    second: str
    chosen: str


def pair_sequence(keys: Sequence[str], seed: int | str) -> list[tuple[str, str]]:
    """Every pair of ``keys`` once, order and sides shuffled by ``seed`` (reproducibly)."""
    rng = random.Random(str(seed))
    pairs: list[tuple[str, str]] = []
    for a, b in itertools.combinations(keys, 2):
        pairs.append((a, b) if rng.random() < 0.5 else (b, a))
    rng.shuffle(pairs)
    return pairs


def check_pairs(choices: Sequence[PairChoice], keys: Sequence[str]) -> list[PairChoice]:
    """Check that ``choices`` answer every pair of ``keys`` once, each with one of its two.

    Raises
    ------
    RatingError
        Naming the missing or repeated pair, or the choice outside its pair.
    """
    expected = {frozenset(p) for p in itertools.combinations(keys, 2)}
    seen: set[frozenset[str]] = set()
    for c in choices:
        pair = frozenset((c.first, c.second))
        if pair not in expected or pair in seen:
            raise RatingError(f"comparison {c.first!r} / {c.second!r}: expected each pair of {list(keys)} once")
        if c.chosen not in (c.first, c.second):
            raise RatingError(f"chose {c.chosen!r} in the pair {c.first!r} / {c.second!r}: expected one of the two")
        seen.add(pair)
    if seen != expected:
        missing = sorted("/".join(sorted(p)) for p in expected - seen)
        raise RatingError(f"{len(seen)} of {len(expected)} pairwise comparisons answered; missing {missing}")
    return list(choices)


def write_pairs(path: Path, pid: str, condition: str, choices: Sequence[PairChoice], simulated: bool) -> None:
    """Write the comparisons of one condition atomically (TSV, :data:`PAIR_COLUMNS`)."""
    buf = io.StringIO()
    w = csv.writer(buf, delimiter="\t", lineterminator="\n")
    w.writerow(PAIR_COLUMNS)
    for c in choices:
        w.writerow([f"sub-{pid}", condition, c.position, c.first, c.second, c.chosen, str(simulated).lower()])
    atomic_write(path, buf.getvalue())
