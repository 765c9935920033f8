"""Wide tables for statistics programs (JASP, SPSS, jamovi): one row per participant.

The report's tables are long (one row per participant, condition and metric).
A repeated-measures ANOVA or Friedman test in JASP or SPSS wants the other
shape: one row per participant and one column per metric and condition, named
``<metric>_<condition>`` (``mental_voice``, ``time_total_s_tactile``). Every
analysed participant of ``participants.tsv`` (withdrawn ones are left out
unless asked for) has a row; a value that was not recorded (an unfinished run,
a missing rating) is an empty cell.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

__all__ = ["ID_COLUMNS", "ratings_wide", "wide_by_condition"]

#: The participant columns that lead every wide table, from ``participants.tsv``.
ID_COLUMNS = ("participant_id", "condition_order", "simulated")


def wide_by_condition(
    long: pd.DataFrame,
    participants: pd.DataFrame,
    *,
    metrics: Sequence[str],
    conditions: Sequence[str],
) -> pd.DataFrame:
    """Pivot a per-participant-and-condition table to one row per participant.

    Parameters
    ----------
    long : DataFrame
        One row per participant and condition: ``participant_id``,
        ``condition`` and one column per metric.
    participants : DataFrame
        ``participants.tsv`` as loaded: its :data:`ID_COLUMNS` lead the result,
        in its row order.
    metrics : sequence of str
        Columns of ``long`` to spread, in the order they should appear.
    conditions : sequence of str
        Conditions, in the order their columns should appear within a metric.

    Returns
    -------
    DataFrame
        :data:`ID_COLUMNS`, then ``<metric>_<condition>`` for each metric and,
        within it, each condition. Shape (n_participants, 3 + n_metrics * n_conditions).

    Raises
    ------
    ValueError
        If ``long`` lists a participant and condition twice, or lacks a metric.
    """
    missing = [m for m in metrics if m not in long.columns]
    if missing:
        raise ValueError(f"wide table: columns {missing!r} not in the long table (has {list(long.columns)!r})")
    keys = long[["participant_id", "condition"]]
    if keys.duplicated().any():
        first = keys[keys.duplicated()].iloc[0].tolist()
        raise ValueError(f"wide table: participant and condition {first!r} appear twice")
    ids = participants[list(ID_COLUMNS)].reset_index(drop=True)
    columns = pd.MultiIndex.from_product([list(metrics), list(conditions)])
    spread = long.pivot(index="participant_id", columns="condition", values=list(metrics))
    spread = spread.reindex(index=ids["participant_id"], columns=columns)
    for metric in metrics:  # integer metrics stay integers (empty, not NaN, where missing)
        if pd.api.types.is_integer_dtype(long[metric]):
            for condition in conditions:
                spread[(metric, condition)] = spread[(metric, condition)].astype("Int64")
    spread.columns = [f"{metric}_{condition}" for metric, condition in spread.columns]
    return pd.concat([ids, spread.reset_index(drop=True)], axis=1)


def ratings_wide(
    ratings: pd.DataFrame,
    raw_tlx: pd.DataFrame,
    participants: pd.DataFrame,
    *,
    items: Sequence[str],
    conditions: Sequence[str],
    weighted_tlx: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """The raw ratings (as rated, no inversion) and the raw TLX, one row per participant.

    Parameters
    ----------
    ratings : DataFrame
        Long ratings: participant_id, condition, item, value (integer, raw).
    raw_tlx : DataFrame
        :func:`analysis.tlx.raw_tlx`: participant_id, condition, raw_tlx.
    participants : DataFrame
        ``participants.tsv`` as loaded.
    items : sequence of str
        The protocol's item keys, in protocol order.
    conditions : sequence of str
    weighted_tlx : DataFrame, optional
        :func:`analysis.tlx.weighted_tlx` (participant_id, condition,
        weighted_tlx) when the study has pairwise comparisons.

    Returns
    -------
    DataFrame
        :data:`ID_COLUMNS`, ``<item>_<condition>`` for every item (integers on
        the protocol's scale, empty where not rated), then ``raw_tlx_<condition>``
        (and ``weighted_tlx_<condition>`` with ``weighted_tlx``).
    """
    per_run = ratings.pivot(index=["participant_id", "condition"], columns="item", values="value")
    per_run = per_run.reindex(columns=list(items)).reset_index()
    for item in items:
        per_run[item] = per_run[item].astype("Int64")
    per_run = per_run.merge(raw_tlx[["participant_id", "condition", "raw_tlx"]], how="left")
    scores = ["raw_tlx"]
    if weighted_tlx is not None:
        per_run = per_run.merge(weighted_tlx[["participant_id", "condition", "weighted_tlx"]], how="left")
        scores.append("weighted_tlx")
    return wide_by_condition(per_run, participants, metrics=[*items, *scores], conditions=conditions)
