"""Wide tables (one row per participant, ``<metric>_<condition>`` columns) for JASP and SPSS."""

from __future__ import annotations

import pandas as pd
import pytest
from synthetic_study import CONDITIONS, ITEMS, RATINGS

from analysis.report import build_report
from analysis.wide import ratings_wide, wide_by_condition


@pytest.fixture(scope="module")
def tables(study_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("report-wide")
    build_report(study_dir, out, evaluate=False)
    return out / "tables"


def test_ratings_wide_holds_every_raw_rating(tables) -> None:
    wide = pd.read_csv(tables / "ratings_wide.csv")
    assert wide["participant_id"].tolist() == list(RATINGS)
    expected = ["participant_id", "condition_order", "simulated"]
    expected += [f"{m}_{c}" for m in (*ITEMS, "raw_tlx") for c in ("voice", "joystick", "tactile")]
    assert list(wide.columns) == expected
    row = wide.set_index("participant_id").loc["sub-P02"]
    for item, values in RATINGS["sub-P02"].items():  # raw, as rated (no inversion)
        assert [row[f"{item}_{c}"] for c in CONDITIONS] == list(values)
    workload = {k: RATINGS["sub-P02"][k] for k in ITEMS[:5]}  # raw TLX: higher = more load on every subscale
    workload["performance"] = tuple(11 - v for v in workload["performance"])  # "how successful", 1..10: reversed
    tlx = [sum(values[i] for values in workload.values()) / 5 for i in range(3)]
    assert [row[f"raw_tlx_{c}"] for c in CONDITIONS] == pytest.approx(tlx)
    long = pd.read_csv(tables / "ratings_per_participant.csv")
    assert len(long) == wide.shape[0] * len(ITEMS) * 3  # the same numbers, reshaped


def test_task_metrics_wide_matches_the_long_table(tables) -> None:
    wide = pd.read_csv(tables / "task_metrics_wide.csv").set_index("participant_id")
    long = pd.read_csv(tables / "task_metrics_per_run.csv")
    assert wide.shape == (4, 2 + 11 * 3)
    for rec in long.to_dict("records"):
        for metric in ("time_total_s", "path_length_m", "n_commands", "min_clearance_m"):
            got, want = wide.loc[rec["participant_id"], f"{metric}_{rec['condition']}"], rec[metric]
            assert got == pytest.approx(want, nan_ok=True)


def test_missing_values_are_empty_and_integers_stay_integers() -> None:
    long = pd.DataFrame({"participant_id": ["sub-A", "sub-A", "sub-B"], "condition": ["voice", "tactile", "voice"],
                         "n_stops": [1, 2, 3], "time_s": [1.5, 2.5, 3.5]})
    parts = pd.DataFrame({"participant_id": ["sub-A", "sub-B", "sub-C"], "order_index": [0, 1, 2],
                          "condition_order": ["voice,tactile"] * 3, "simulated": [True, True, False]})
    wide = wide_by_condition(long, parts, metrics=["n_stops", "time_s"], conditions=["voice", "tactile"])
    assert wide.to_csv(index=False).splitlines() == [
        "participant_id,condition_order,simulated,n_stops_voice,n_stops_tactile,time_s_voice,time_s_tactile",
        'sub-A,"voice,tactile",True,1,2,1.5,2.5',
        'sub-B,"voice,tactile",True,3,,3.5,',
        'sub-C,"voice,tactile",False,,,,',
    ]


def test_a_run_listed_twice_is_refused() -> None:
    long = pd.DataFrame({"participant_id": ["sub-A", "sub-A"], "condition": ["voice", "voice"], "n": [1, 2]})
    parts = pd.DataFrame({"participant_id": ["sub-A"], "condition_order": ["voice"], "simulated": [True]})
    with pytest.raises(ValueError, match=r"'sub-A', 'voice'\] appear twice"):
        wide_by_condition(long, parts, metrics=["n"], conditions=["voice"])


def test_no_ratings_yet_gives_empty_columns() -> None:
    ratings = pd.DataFrame({c: pd.Series(dtype=object) for c in ("participant_id", "condition", "item", "value")})
    tlx = pd.DataFrame({c: pd.Series(dtype=object) for c in ("participant_id", "condition", "raw_tlx")})
    parts = pd.DataFrame({"participant_id": ["sub-A"], "condition_order": ["voice"], "simulated": [False]})
    wide = ratings_wide(ratings, tlx, parts, items=["mental"], conditions=["voice"])
    assert list(wide.columns) == ["participant_id", "condition_order", "simulated", "mental_voice", "raw_tlx_voice"]
    assert wide["mental_voice"].isna().all()
