"""Order (position) effects against hand-computed values, and the per-run timelines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from scipy import stats

from analysis.loading import ConditionRun, load_study
from analysis.order_effects import position_balance, position_effects
from analysis.ratings import oriented_ratings
from analysis.timelines import run_timeline, timeline_plot


def _mental(study) -> pd.DataFrame:
    scored = oriented_ratings(study.ratings, study.protocol)
    part = scored[scored["item"] == "mental"]
    return part.assign(metric="mental")[["participant_id", "condition", "metric", "score"]].rename(
        columns={"score": "value"})


def test_position_means_and_friedman_by_hand(study_dir) -> None:
    # mental, inverted 11 - x, by run position (orders from the fixture's participants.tsv):
    #   P01 v,j,t: 5, 7, 9   P02 j,t,v: 6, 8, 4   P03 t,v,j: 9, 6, 5   P04 v,t,j: 3, 8, 8
    study = load_study(study_dir)
    summary, tests = position_effects(_mental(study), study.participants, 3)
    means = summary.set_index("position")["mean"]
    assert means[1] == pytest.approx(23 / 4) and means[2] == pytest.approx(29 / 4) and means[3] == pytest.approx(26 / 4)
    expected = stats.friedmanchisquare([5, 6, 9, 3], [7, 8, 6, 8], [9, 4, 5, 8])
    assert tests[0].n == 4 and tests[0].statistic == pytest.approx(expected.statistic)


def test_position_balance_counts_each_condition_in_each_position(study_dir) -> None:
    study = load_study(study_dir)
    table = position_balance(study.participants, ["voice", "joystick", "tactile"])
    # voice: P01 1st, P02 3rd, P03 2nd, P04 1st
    assert table.loc["voice"].tolist() == [2, 1, 1]
    assert table.sum(axis=0).tolist() == [4, 4, 4] and table.sum(axis=1).tolist() == [4, 4, 4]


def _run() -> ConditionRun:
    t = np.round(np.arange(0, 3.0, 0.05), 2)
    trajectory = pd.DataFrame({"t": 100.0 + t, "x": 0.0, "y": 0.0, "yaw": 0.0, "linear": np.minimum(t, 1.0) * 0.1,
                               "angular": 0.0, "cmd_linear": 0.1, "cmd_angular": 0.0, "intent": "", "phase": "start"})
    events = [
        {"t_mono": 100.0, "kind": "trial_start"},
        {"t_mono": 100.0, "kind": "phase", "name": "start"},
        {"t_mono": 101.0, "kind": "intent", "intent": "neutral", "raw": "neutral"},
        {"t_mono": 101.1, "kind": "intent", "intent": "neutral", "raw": "stop"},
        {"t_mono": 101.2, "kind": "intent", "intent": "turn_left", "raw": "turn_left"},
        {"t_mono": 101.5, "kind": "safety", "reason": "estop"},
        {"t_mono": 101.6, "kind": "safety", "reason": "clamped"},
        {"t_mono": 102.0, "kind": "fault", "reason": "link_lost"},
        {"t_mono": 102.5, "kind": "trial_end", "reason": "fault"},
    ]
    return ConditionRun("sub-P01", "tactile", Path("."), events, trajectory, None)


def test_a_run_timeline_collects_series_and_marks_in_trial_time() -> None:
    timeline = run_timeline(_run())
    assert timeline.speeds["t"].iloc[0] == pytest.approx(0.0) and timeline.duration == pytest.approx(2.95)
    assert timeline.intents.values.tolist() == [[pytest.approx(1.0), "neutral"], [pytest.approx(1.2), "turn_left"]]
    assert timeline.phases == [(0.0, "start")]
    assert timeline.estops == [(pytest.approx(1.5), "estop")]  # a clamp is not a stop
    assert timeline.faults == [(pytest.approx(2.0), "link_lost")] and timeline.end_reason == "fault"


def test_timeline_plot_draws_both_panels() -> None:
    fig = Figure()
    top, bottom = fig.subplots(2, 1)
    timeline_plot((top, bottom), run_timeline(_run()), limits={"max_linear": 0.15, "max_angular": 0.15}, title="P01")
    assert len(top.lines) >= 2 and len(bottom.lines) >= 2  # commanded and measured, plus the marks
    assert top.get_ylim()[1] == pytest.approx(0.15 * 1.15)
    assert "ended: fault" in top.get_title(loc="left")
