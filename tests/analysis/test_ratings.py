"""Inverted means, standard deviations and raw TLX against numbers computed by hand."""

from __future__ import annotations

import pandas as pd
import pytest

from analysis.loading import load_study
from analysis.ratings import DAGGER, oriented_ratings, rating_items, summarize_ratings
from analysis.tlx import raw_tlx

CONDITIONS = ["voice", "joystick", "tactile"]


def _summary(study_dir):
    study = load_study(study_dir)
    return study, summarize_ratings(study.ratings, study.protocol, CONDITIONS).set_index(["item", "condition"])


def test_inverted_items_come_from_the_protocol(study_dir):
    study = load_study(study_dir)
    inverted = {i.key for i in rating_items(study.protocol) if i.inverted}
    assert inverted == {"mental", "physical", "temporal", "frustration"}
    labels = set(summarize_ratings(study.ratings, study.protocol, CONDITIONS)["label"])
    assert f"Mental demand{DAGGER}" in labels and "Performance" in labels and f"Performance{DAGGER}" not in labels


def test_inverted_means_and_std_by_hand(study_dir):
    _, s = _summary(study_dir)
    # "mental" raw ratings (voice, joystick, tactile) of P01..P04:
    #   (6,4,2) (7,5,3) (5,6,2) (8,3,3); inverted 11 - x:
    #   voice 5,4,6,3 -> mean 18/4 = 4.5; joystick 7,6,5,8 -> 26/4 = 6.5;
    #   tactile 9,8,9,8 -> 34/4 = 8.5.
    assert s.loc[("mental", "voice"), "mean"] == pytest.approx(4.5)
    assert s.loc[("mental", "joystick"), "mean"] == pytest.approx(6.5)
    assert s.loc[("mental", "tactile"), "mean"] == pytest.approx(8.5)
    # voice: deviations .5 -.5 1.5 -1.5, squares sum to 5, / (n-1 = 3), sqrt -> 1.290994
    assert s.loc[("mental", "voice"), "std"] == pytest.approx((5 / 3) ** 0.5)
    # tactile 9,8,9,8: deviations +-.5, squares sum 1, / 3 -> sqrt(1/3) = 0.57735
    assert s.loc[("mental", "tactile"), "std"] == pytest.approx((1 / 3) ** 0.5)
    # "performance" is not inverted: voice 6,5,7,4 -> 22/4 = 5.5
    assert s.loc[("performance", "voice"), "mean"] == pytest.approx(5.5)
    assert s.loc[("mental", "voice"), "n"] == 4


def test_raw_tlx_by_hand(study_dir):
    study = load_study(study_dir)
    tlx = raw_tlx(study.ratings, study.protocol, CONDITIONS).set_index(["participant_id", "condition"])
    # P01 voice raw: mental 6, physical 5, temporal 4, performance 6, frustration 6. The pilot's
    # performance asks "how successful" (inverted = false), so as workload it is 11 - 6 = 5:
    # (6+5+4+5+6)/5 = 26/5 = 5.2 (intuitiveness 5 is not a TLX item)
    assert tlx.loc[("sub-P01", "voice"), "raw_tlx"] == pytest.approx(5.2)
    # P04 tactile: 3 + 2 + 5 + (11 - 8) + 1 = 14 -> 2.8
    assert tlx.loc[("sub-P04", "tactile"), "raw_tlx"] == pytest.approx(2.8)
    assert set(tlx["n_items"]) == {5}
    assert len(tlx) == 12


def test_inversion_uses_the_protocol_scale():
    protocol = {"questionnaire": {"scale": [0, 20], "items": [{"key": "mental", "inverted": True}]}}
    ratings = pd.DataFrame({"participant_id": ["sub-A"], "condition": ["voice"], "item": ["mental"], "value": [3]})
    assert oriented_ratings(ratings, protocol)["score"].tolist() == [17.0]
