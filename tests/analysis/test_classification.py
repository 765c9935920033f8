"""Per-participant calibration accuracy and the aggregated confusion matrix."""

from __future__ import annotations

import json

import numpy as np
import pytest
from synthetic_study import CONFUSION

from analysis.classification import from_reports, summarize_classification
from analysis.loading import StudyDataError, load_study


def test_from_reports(study_dir):
    summary = from_reports(load_study(study_dir))
    assert summary is not None and summary.source == "calibration reports" and summary.method == "ck-svm"
    # trace of the fixture's matrix is 36+37+35+38+36 = 182 of 200; participant k moves k
    # windows off the diagonal: accuracy (182 - k) / 200
    assert summary.per_participant["accuracy"].tolist() == pytest.approx([0.91, 0.905, 0.90, 0.895])
    assert summary.mean_accuracy == pytest.approx((0.91 + 0.905 + 0.90 + 0.895) / 4)
    expected = 4 * np.array(CONFUSION)
    expected[0, 0] -= 0 + 1 + 2 + 3
    expected[0, 1] += 0 + 1 + 2 + 3
    np.testing.assert_array_equal(summary.confusion, expected)
    frame = summary.confusion_frame()
    assert list(frame.index) == ["turn_left", "turn_right", "speed_up", "stop", "neutral"]


def test_bad_confusion_names_the_file(fresh_study):
    path = fresh_study / "sub-P02" / "calib" / "sub-P02_calib-report.json"
    report = json.loads(path.read_text())
    report["confusion"] = [[1, 2], [3, 4]]
    path.write_text(json.dumps(report))
    with pytest.raises(StudyDataError, match=r"sub-P02_calib-report\.json: confusion of shape \(2, 2\)"):
        from_reports(load_study(fresh_study))


def test_no_reports(fresh_study):
    for path in fresh_study.glob("sub-*/calib/*_calib-report.json"):
        path.unlink()
    assert from_reports(load_study(fresh_study)) is None


def test_offline_evaluation_of_the_recorded_windows(fresh_study):
    # two participants keep their windows (each fit takes about 2 s)
    for pid in ("sub-P03", "sub-P04"):
        (fresh_study / pid / "calib" / f"{pid}_calib-windows.npz").unlink()
    summary = summarize_classification(load_study(fresh_study), evaluate=True)
    assert summary.source.startswith("offline evaluation")
    per = summary.per_participant
    assert per["participant_id"].tolist() == ["sub-P01", "sub-P02"]
    assert per["n_windows"].tolist() == [200, 200]
    # the report's accuracies are kept beside the fresh ones
    assert per["calibration_accuracy"].tolist() == pytest.approx([0.91, 0.905])
    # the fixture's intents are separable blobs: the CK-SVM gets the held-out 20 % right
    assert per["accuracy"].min() >= 0.9
    assert summary.confusion.sum() == 2 * 40  # 20 % of 200 windows per participant, one seed


def test_a_withdrawn_participants_windows_are_not_evaluated(fresh_study):
    from synthetic_study import mark_withdrawn

    for pid in ("sub-P03", "sub-P04"):
        (fresh_study / pid / "calib" / f"{pid}_calib-windows.npz").unlink()
    mark_withdrawn(fresh_study, "sub-P02")
    per = summarize_classification(load_study(fresh_study), evaluate=True).per_participant
    assert per["participant_id"].tolist() == ["sub-P01"] and per["n_windows"].tolist() == [200]
    everyone = summarize_classification(load_study(fresh_study, include_withdrawn=True), evaluate=True)
    assert everyone.per_participant["participant_id"].tolist() == ["sub-P01", "sub-P02"]
