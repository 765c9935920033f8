"""Order (position) effects: does a metric change with the place a condition had in the run order?

Each participant ran the conditions in their row of the balanced Latin
square (``participants.tsv`` ``condition_order``). Re-labelling every value by
its position (1st, 2nd, 3rd run) instead of its condition and running the
same within-subject Friedman test asks whether participants got better
(learning) or worse (fatigue) over the session, whatever the interface. With
a complete balanced square each condition is equally often in each position,
so a position effect adds variance but does not bias the condition means;
with an incomplete square (n not a multiple of the number of orders) it can,
and :func:`position_balance` shows by how much the design departs from balance.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from analysis.statistics import FriedmanResult, within_subject_tests

__all__ = ["by_position", "position_balance", "position_effects", "position_label"]


def position_label(position: int) -> str:
    """``1`` -> "1st run", ``2`` -> "2nd run", ..."""
    suffix = {1: "st", 2: "nd", 3: "rd"}.get(position if position < 20 else position % 10, "th")
    return f"{position}{suffix} run"


def _positions(participants: pd.DataFrame) -> dict[tuple[str, str], int]:
    """(participant, condition) -> 1-based position in that participant's run order."""
    out = {}
    for pid, order in zip(participants["participant_id"], participants["condition_order"], strict=True):
        for k, condition in enumerate(c.strip() for c in str(order).split(",")):
            out[(pid, condition)] = k + 1
    return out


def by_position(long: pd.DataFrame, participants: pd.DataFrame) -> pd.DataFrame:
    """``long`` (participant_id, condition, metric, value) with ``position`` and its ``position_label``."""
    positions = _positions(participants)
    out = long.copy()
    out["position"] = [positions.get((p, c)) for p, c in zip(out["participant_id"], out["condition"], strict=True)]
    out = out.dropna(subset=["position"])
    out["position"] = out["position"].astype(int)
    out["position_label"] = out["position"].map(position_label)
    return out


def position_effects(
    long: pd.DataFrame, participants: pd.DataFrame, n_conditions: int, metrics: Sequence[str] | None = None
) -> tuple[pd.DataFrame, list[FriedmanResult]]:
    """Mean ± SD of each metric by run position, and a Friedman test across positions.

    Parameters
    ----------
    long : DataFrame
        participant_id, condition, metric, value (one row each).
    participants : DataFrame
        participant_id and condition_order (``participants.tsv``).
    n_conditions : int
        Number of positions.
    metrics : sequence of str, optional
        Every metric to report, in order, whether or not it has values (a test
        without data says why it is not computable); default those in ``long``.

    Returns
    -------
    summary : DataFrame
        metric, position, label, n, mean, std (ddof = 1).
    friedman : list of FriedmanResult
        One per metric, positions as the within-subject factor (complete cases).
    """
    labelled = by_position(long, participants)
    labels = [position_label(k) for k in range(1, n_conditions + 1)]
    rows = []
    for metric in (pd.unique(labelled["metric"]) if metrics is None else metrics):
        part = labelled[labelled["metric"] == metric]
        for k, label in enumerate(labels, start=1):
            v = part.loc[part["position"] == k, "value"].astype(float).dropna()
            rows.append({"metric": metric, "position": k, "label": label, "n": int(v.size),
                         "mean": float(v.mean()) if v.size else float("nan"),
                         "std": float(v.std(ddof=1)) if v.size > 1 else float("nan")})
    tests, _ = within_subject_tests(labelled, value="value", metric="metric", conditions=labels,
                                    condition="position_label", metrics=metrics)
    return pd.DataFrame(rows), tests


def position_balance(participants: pd.DataFrame, conditions: Sequence[str]) -> pd.DataFrame:
    """How many participants ran each condition in each position (rows conditions, columns positions)."""
    positions = _positions(participants)
    table = pd.DataFrame(0, index=list(conditions), columns=[position_label(k) for k in range(1, len(conditions) + 1)])
    for (_, condition), k in positions.items():
        if condition in table.index:
            table.loc[condition, position_label(k)] += 1
    return table.rename_axis(index="condition")
