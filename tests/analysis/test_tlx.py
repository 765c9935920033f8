"""Raw and weighted NASA-TLX against a hand-computed example (Hart & Staveland's procedure)."""

from __future__ import annotations

import itertools

import pandas as pd
import pytest

from analysis.tlx import raw_tlx, tlx_items, tlx_weights, weighted_tlx, workload_ratings

SUBSCALES = ("mental", "physical", "temporal", "performance", "effort", "frustration")
TLX_PROTOCOL = {
    "questionnaire": {
        "scale": [0, 100],
        "tlx_items": list(SUBSCALES),
        "items": [{"key": k, "inverted": True} for k in SUBSCALES] + [{"key": "intuitiveness", "inverted": False}],
    }
}
# One participant, one condition, rated on 0..100.
RATED = {"mental": 70, "physical": 20, "temporal": 50, "performance": 30, "effort": 60, "frustration": 40,
         "intuitiveness": 90}
# A consistent preference mental > effort > temporal > performance > frustration > physical, so in the
# 15 pairs mental is picked 5 times, effort 4, temporal 3, performance 2, frustration 1, physical 0.
RANK = ("mental", "effort", "temporal", "performance", "frustration", "physical")


def _ratings(pid: str = "sub-P01", condition: str = "tactile", values: dict[str, int] = RATED) -> pd.DataFrame:
    return pd.DataFrame({"participant_id": pid, "condition": condition, "item": list(values),
                         "value": list(values.values())})


def _pairs(pid: str = "sub-P01", condition: str = "tactile", rank=RANK, pairs=None) -> pd.DataFrame:
    pairs = list(itertools.combinations(SUBSCALES, 2)) if pairs is None else pairs
    rows = [{"participant_id": pid, "condition": condition, "position": i + 1, "first": a, "second": b,
             "chosen": min((a, b), key=rank.index), "simulated": False} for i, (a, b) in enumerate(pairs)]
    return pd.DataFrame(rows)


def test_weights_count_how_often_each_subscale_was_picked() -> None:
    weights = tlx_weights(_pairs(), SUBSCALES).iloc[0]
    assert {s: int(weights[s]) for s in SUBSCALES} == {
        "mental": 5, "physical": 0, "temporal": 3, "performance": 2, "effort": 4, "frustration": 1}


def test_weighted_and_raw_tlx_by_hand() -> None:
    # weighted: (70*5 + 20*0 + 50*3 + 30*2 + 60*4 + 40*1) / 15 = (350 + 0 + 150 + 60 + 240 + 40) / 15 = 840 / 15 = 56
    # raw: (70 + 20 + 50 + 30 + 60 + 40) / 6 = 270 / 6 = 45 (intuitiveness is not a subscale)
    weighted = weighted_tlx(_ratings(), _pairs(), TLX_PROTOCOL, ["tactile"]).iloc[0]
    assert weighted["weighted_tlx"] == pytest.approx(56.0)
    assert weighted["w_mental"] == 5 and weighted["w_physical"] == 0
    raw = raw_tlx(_ratings(), TLX_PROTOCOL, ["tactile"]).iloc[0]
    assert raw["raw_tlx"] == pytest.approx(45.0) and raw["n_items"] == 6


def test_presentation_order_and_side_do_not_change_the_weights() -> None:
    flipped = [(b, a) for a, b in reversed(list(itertools.combinations(SUBSCALES, 2)))]
    weighted = weighted_tlx(_ratings(), _pairs(pairs=flipped), TLX_PROTOCOL, ["tactile"]).iloc[0]
    assert weighted["weighted_tlx"] == pytest.approx(56.0)


def test_a_positively_worded_item_is_reversed_for_workload() -> None:
    # The pilot's performance asks "how successful" (inverted = false): as workload 1..10 -> 11 - x.
    protocol = {"questionnaire": {"scale": [1, 10], "items": [
        {"key": "mental", "inverted": True}, {"key": "performance", "inverted": False},
        {"key": "intuitiveness", "inverted": False}]}}
    ratings = _ratings(values={"mental": 6, "performance": 8, "intuitiveness": 9})
    work = workload_ratings(ratings, protocol).set_index("item")["workload"]
    assert work.to_dict() == {"mental": 6.0, "performance": 3.0}
    assert raw_tlx(ratings, protocol, ["tactile"])["raw_tlx"].iloc[0] == pytest.approx(4.5)  # (6 + 3) / 2


def test_tlx_items_default_to_the_standard_names_and_follow_the_protocol() -> None:
    old = {"questionnaire": {"items": [{"key": k} for k in ("mental", "effort", "intuitiveness")]}}
    assert tlx_items(old) == ["mental", "effort"]
    assert tlx_items(TLX_PROTOCOL) == list(SUBSCALES)


@pytest.mark.parametrize(
    ("pairs", "match"),
    [
        (list(itertools.combinations(SUBSCALES, 2))[:-1], r"14 pairwise comparisons; expected each of the 15 pairs"),
        (
            list(itertools.combinations(SUBSCALES, 2))[:-1] + [("mental", "physical")],
            r"missing: \['effort/frustration'\]",
        ),
    ],
)
def test_incomplete_or_repeated_comparisons_are_refused(pairs, match) -> None:
    with pytest.raises(ValueError, match=match):
        tlx_weights(_pairs(pairs=pairs), SUBSCALES)


def test_a_choice_outside_its_pair_is_refused() -> None:
    pairs = _pairs()
    pairs.loc[0, "chosen"] = "effort"  # the first pair is mental / physical
    with pytest.raises(ValueError, match=r"chose 'effort' in the pair 'mental' / 'physical'"):
        tlx_weights(pairs, SUBSCALES)
