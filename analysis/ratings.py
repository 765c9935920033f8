"""Questionnaire ratings: orientation (inverted items) and summaries (TLX scores: :mod:`analysis.tlx`).

The protocol's ``[questionnaire]`` table says which items are inverted
(``inverted = true``): on a ``[low, high]`` scale an inverted item scores
``low + high - value`` (``11 - x`` on 1..10), so that higher is better for every
metric, as in the paper's Fig. 5 (right). Inverted labels carry a dagger.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import pandas as pd

__all__ = [
    "DAGGER",
    "RatingItem",
    "oriented_ratings",
    "rating_items",
    "summarize_ratings",
]

DAGGER = "\N{DAGGER}"


@dataclass(frozen=True, slots=True)
class RatingItem:
    """One questionnaire item as the protocol defines it.

    Attributes
    ----------
    key : str
        Column value in the ratings files (``"mental"``).
    label : str
        Human label (``"Mental demand"``).
    inverted : bool
        True when higher raw values are worse (demand, frustration).
    """

    key: str
    label: str
    inverted: bool

    @property
    def display(self) -> str:
        """The label with a dagger when the item is inverted."""
        return f"{self.label}{DAGGER}" if self.inverted else self.label


def rating_items(protocol: Mapping[str, Any]) -> list[RatingItem]:
    """The questionnaire items of ``protocol``, in protocol order."""
    return [
        RatingItem(str(i["key"]), str(i.get("label", i["key"])), bool(i.get("inverted", False)))
        for i in protocol["questionnaire"]["items"]
    ]


def oriented_ratings(ratings: pd.DataFrame, protocol: Mapping[str, Any]) -> pd.DataFrame:
    """Add the higher-is-better ``score`` to long-format ratings.

    Parameters
    ----------
    ratings : DataFrame
        Columns participant_id, condition, item, value (raw, on the protocol's scale).
    protocol : mapping
        The study protocol (``[questionnaire]`` scale and items).

    Returns
    -------
    DataFrame
        ``ratings`` plus ``inverted`` (bool), ``label`` (with dagger when
        inverted) and ``score`` (``low + high - value`` if inverted, else ``value``).
    """
    low, high = protocol["questionnaire"]["scale"]
    items = {i.key: i for i in rating_items(protocol)}
    out = ratings.copy()
    out["inverted"] = [items[k].inverted for k in out["item"]]
    out["label"] = [items[k].display for k in out["item"]]
    out["score"] = out["value"].where(~out["inverted"], low + high - out["value"]).astype(float)
    return out


def summarize_ratings(
    ratings: pd.DataFrame, protocol: Mapping[str, Any], conditions: Sequence[str]
) -> pd.DataFrame:
    """Mean and standard deviation of the oriented score per item and condition.

    Returns
    -------
    DataFrame
        One row per (item, condition), items in protocol order and conditions
        in ``conditions`` order: item, label, inverted, condition, n, mean, std
        (sample standard deviation, ddof = 1; NaN when n < 2).
    """
    scored = oriented_ratings(ratings, protocol)
    rows = []
    for item in rating_items(protocol):
        for condition in conditions:
            s = scored.loc[(scored["item"] == item.key) & (scored["condition"] == condition), "score"]
            rows.append(
                {
                    "item": item.key,
                    "label": item.display,
                    "inverted": item.inverted,
                    "condition": condition,
                    "n": int(s.size),
                    "mean": float(s.mean()) if s.size else float("nan"),
                    "std": float(s.std(ddof=1)) if s.size > 1 else float("nan"),
                }
            )
    return pd.DataFrame(rows)
