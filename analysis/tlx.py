"""NASA-TLX scores from the protocol alone: raw TLX and, with the pairwise comparisons, weighted TLX.

Which items are TLX subscales comes from the protocol's
``[questionnaire].tlx_items`` (default: the items whose keys are standard
subscale names, :data:`TLX_SUBSCALES`). Each subscale is first put in the
*workload* direction (higher = more load): an item with ``inverted = true``
(higher raw is worse: every subscale of the standard TLX) is used as rated;
an item with ``inverted = false`` (the pilot's "how successful" performance)
is reversed to ``low + high - value``.

- Raw TLX: the mean of a participant's workload-oriented subscales for one
  condition (Hart 2006, "raw TLX").
- Weighted TLX (Hart & Staveland 1988): after rating, the participant picks,
  in each of the ``n (n - 1) / 2`` pairs of subscales (15 for six), the one that
  contributed more to the workload. A subscale's weight is how often it was
  picked (0..5 for six); the weighted TLX is ``sum(w_i * x_i) / sum(w_i)`` (the
  sum of the weights is 15).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import pandas as pd

from analysis.loading import PAIR_COLUMNS

__all__ = [
    "PAIR_COLUMNS",
    "TLX_SUBSCALES",
    "raw_tlx",
    "tlx_items",
    "tlx_pairs_expected",
    "tlx_weights",
    "weighted_tlx",
    "workload_ratings",
]

TLX_SUBSCALES: tuple[str, ...] = ("mental", "physical", "temporal", "performance", "effort", "frustration")
"""The standard subscales' keys, in the order of the TLX rating sheet."""


def tlx_items(protocol: Mapping[str, Any]) -> list[str]:
    """The protocol's TLX subscales, in item order.

    ``[questionnaire].tlx_items`` when given; otherwise every item whose key
    is one of :data:`TLX_SUBSCALES` (so a study written before the key
    existed keeps its five-item raw TLX).
    """
    questionnaire = protocol["questionnaire"]
    keys = [str(item["key"]) for item in questionnaire["items"]]
    listed = questionnaire.get("tlx_items")
    if listed is None:
        return [k for k in keys if k in TLX_SUBSCALES]
    return [k for k in keys if k in set(listed)]


def tlx_pairs_expected(subscales: Sequence[str]) -> set[frozenset[str]]:
    """Every unordered pair of ``subscales`` (15 for the six of the standard TLX)."""
    return {frozenset(pair) for pair in itertools.combinations(subscales, 2)}


def workload_ratings(ratings: pd.DataFrame, protocol: Mapping[str, Any]) -> pd.DataFrame:
    """The TLX subscales' ratings in the workload direction (higher = more load).

    Parameters
    ----------
    ratings : DataFrame
        Long ratings: participant_id, condition, item, value (raw, on the protocol's scale).
    protocol : mapping
        ``[questionnaire]``: scale, items (``inverted``), optional ``tlx_items``.

    Returns
    -------
    DataFrame
        The rows of TLX items only, plus ``workload`` (float): ``value`` for an
        inverted item, ``low + high - value`` otherwise.
    """
    low, high = protocol["questionnaire"]["scale"]
    inverted = {str(i["key"]): bool(i.get("inverted", False)) for i in protocol["questionnaire"]["items"]}
    out = ratings[ratings["item"].isin(tlx_items(protocol))].copy()
    keep = out["item"].map(inverted).astype(bool)
    out["workload"] = out["value"].where(keep, low + high - out["value"]).astype(float)
    return out


def _ordered(frame: pd.DataFrame, conditions: Sequence[str]) -> pd.DataFrame:
    frame["condition"] = pd.Categorical(frame["condition"], categories=list(conditions), ordered=True)
    frame = frame.sort_values(["participant_id", "condition"], ignore_index=True)
    frame["condition"] = frame["condition"].astype(str)
    return frame


def raw_tlx(ratings: pd.DataFrame, protocol: Mapping[str, Any], conditions: Sequence[str]) -> pd.DataFrame:
    """Raw TLX per participant and condition: the mean workload-oriented subscale.

    Returns
    -------
    DataFrame
        participant_id, condition, n_items, raw_tlx (on the protocol's scale,
        higher = more load); conditions in ``conditions`` order.
    """
    work = workload_ratings(ratings, protocol)
    grouped = work.groupby(["participant_id", "condition"], sort=False)["workload"]
    out = grouped.agg(n_items="size", raw_tlx="mean").reset_index()
    out["raw_tlx"] = out["raw_tlx"].astype(float)
    return _ordered(out, conditions)


def tlx_weights(pairs: pd.DataFrame, subscales: Sequence[str]) -> pd.DataFrame:
    """Each subscale's weight (times picked) per participant and condition.

    Parameters
    ----------
    pairs : DataFrame
        :data:`PAIR_COLUMNS` rows.
    subscales : sequence of str
        The TLX subscales (:func:`tlx_items`).

    Returns
    -------
    DataFrame
        participant_id, condition, then one integer column per subscale.

    Raises
    ------
    ValueError
        If a participant's comparisons for a condition are not every pair
        exactly once, or a choice is not one of its pair (names both).
    """
    expected = tlx_pairs_expected(subscales)
    rows = []
    for (pid, condition), group in pairs.groupby(["participant_id", "condition"], sort=False):
        shown = [frozenset((a, b)) for a, b in zip(group["first"], group["second"], strict=True)]
        if len(shown) != len(expected) or set(shown) != expected:
            missing = sorted("/".join(sorted(p)) for p in expected - set(shown))
            raise ValueError(
                f"{pid} {condition}: {len(shown)} pairwise comparisons; expected each of the "
                f"{len(expected)} pairs of {list(subscales)} once (missing: {missing})"
            )
        counts = dict.fromkeys(subscales, 0)
        for a, b, chosen in zip(group["first"], group["second"], group["chosen"], strict=True):
            if chosen not in (a, b):
                raise ValueError(
                    f"{pid} {condition}: chose {chosen!r} in the pair {a!r} / {b!r}: expected one of the two"
                )
            counts[chosen] += 1
        rows.append({"participant_id": pid, "condition": condition, **counts})
    return pd.DataFrame(rows, columns=["participant_id", "condition", *subscales])


def weighted_tlx(
    ratings: pd.DataFrame, pairs: pd.DataFrame, protocol: Mapping[str, Any], conditions: Sequence[str]
) -> pd.DataFrame:
    """Weighted TLX per participant and condition (only where the comparisons were made).

    Returns
    -------
    DataFrame
        participant_id, condition, weighted_tlx (``sum(w x) / sum(w)``, on the
        protocol's scale, higher = more load), then ``w_<subscale>`` for each
        subscale; conditions in ``conditions`` order. Empty when there are no
        comparisons.
    """
    subscales = tlx_items(protocol)
    weights = tlx_weights(pairs, subscales)
    work = workload_ratings(ratings, protocol).set_index(["participant_id", "condition", "item"])["workload"]
    rows = []
    for record in weights.to_dict("records"):
        key = (record["participant_id"], record["condition"])
        total = sum(record[s] for s in subscales)
        if any((*key, s) not in work.index for s in subscales):
            continue  # a subscale rating is missing: no weighted score
        score = sum(record[s] * work[key + (s,)] for s in subscales) / total
        rows.append({"participant_id": key[0], "condition": key[1], "weighted_tlx": float(score),
                     **{f"w_{s}": int(record[s]) for s in subscales}})
    columns = ["participant_id", "condition", "weighted_tlx", *(f"w_{s}" for s in subscales)]
    return _ordered(pd.DataFrame(rows, columns=columns), conditions)
