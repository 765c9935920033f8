"""The evaluation protocol, calibration-set loading, and the report files' consistency."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.evaluation import (
    PAPER_TABLE_I,
    EvaluationResult,
    MethodScore,
    evaluate_participants,
    load_calibration_sets,
    per_class_metrics,
)
from analysis.evaluation_report import confusion_file_stem, markdown_table, write_report
from analysis.loading import StudyDataError
from interfaces.tactile.skin import DEFAULT_SKIN, grip_dataset

SMALL = dataclasses.replace(DEFAULT_SKIN, n_per_intent=15)


@pytest.fixture(scope="module")
def participants() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    return {f"sim-{i:02d}": grip_dataset(i, params=SMALL) for i in (1, 2)}


def test_protocol_per_participant_splits(participants: dict) -> None:
    calls: list[tuple[str, str, str, int]] = []
    result = evaluate_participants(participants, ["rbf-svm"], [0, 1], dataset="grip", kind="synthetic",
                                   progress=lambda *a: calls.append(a))
    score = result.score("grip", "rbf-svm")
    assert calls == [("grip", "rbf-svm", pid, s) for pid in participants for s in (0, 1)]
    assert score.accuracies.shape == (2, 2) and score.fit_seconds.shape == (2, 2)
    assert np.all(score.fit_seconds > 0)
    # 75 windows, 20 % test = 15 per split (3 per intent); 2 participants x 2 seeds
    assert score.confusion.sum() == 2 * 2 * 15
    np.testing.assert_array_equal(score.confusion.sum(axis=1), [12] * 5)
    # the confusion's diagonal is exactly the accuracies' correct counts
    assert np.trace(score.confusion) == round(score.accuracies.sum() * 15)
    assert score.mean == pytest.approx(score.accuracies.mean(axis=1).mean())
    assert score.std == pytest.approx(np.std(score.accuracies.mean(axis=1), ddof=1))
    assert score.mean > 0.4  # chance is 0.2
    again = evaluate_participants(participants, ["rbf-svm"], [0, 1], dataset="grip", kind="synthetic")
    np.testing.assert_array_equal(again.score("grip", "rbf-svm").accuracies, score.accuracies)


def test_protocol_rejects_bad_input(participants: dict) -> None:
    with pytest.raises(ValueError, match=r"unknown method\(s\) \['svm'\]; expected some of ck-svm"):
        evaluate_participants(participants, ["svm"], [0], dataset="d", kind="synthetic")
    with pytest.raises(ValueError, match=r"dataset 'd' has no participants"):
        evaluate_participants({}, ["rbf-svm"], [0], dataset="d", kind="synthetic")
    X, y = participants["sim-01"]
    with pytest.raises(ValueError, match=r"participant 'p': 2 windows of intent 0 are too few"):
        evaluate_participants({"p": (X[13:], y[13:])}, ["rbf-svm"], [0], dataset="d", kind="synthetic")
    with pytest.raises(ValueError, match=r"participant 'p': expected X \(n, T, rows, cols\)"):
        evaluate_participants({"p": (X[:, 0], y)}, ["rbf-svm"], [0], dataset="d", kind="synthetic")


def test_per_class_metrics_by_hand() -> None:
    confusion = np.diag([4, 3, 2, 1, 0])
    confusion[0, 1] = 1  # a turn_left predicted as turn_right
    m = per_class_metrics(confusion)
    assert list(m.index) == ["turn_left", "turn_right", "speed_up", "stop", "neutral"]
    assert m.loc["turn_left", "recall"] == pytest.approx(4 / 5)
    assert m.loc["turn_right", "precision"] == pytest.approx(3 / 4)
    assert m.loc["turn_right", "recall"] == 1.0
    assert np.isnan(m.loc["neutral", "recall"]) and np.isnan(m.loc["neutral", "precision"])
    assert m.loc["turn_left", "pred_turn_right"] == 1 and m["support"].tolist() == [5, 3, 2, 1, 0]


def _result() -> EvaluationResult:
    def score(dataset: str, kind: str, method: str, acc: list[list[float]]) -> MethodScore:
        a = np.array(acc)
        confusion = np.full((5, 5), 1) + np.diag([10, 9, 8, 7, 6])
        return MethodScore(dataset, kind, method, ("sub-A", "sub-B", "sub-C"), a, np.full(a.shape, 0.25), confusion)

    return EvaluationResult(
        (
            score("simulated", "synthetic", "ck-svm", [[0.9, 1.0], [0.8, 0.9], [1.0, 1.0]]),
            score("simulated", "synthetic", "cnn-circular", [[0.5, 0.6], [0.7, 0.8], [0.6, 0.6]]),
            score("simulated", "synthetic", "rbf-svm", [[0.7, 0.8], [0.6, 0.7], [0.8, 0.9]]),
            score("study 1", "real-world", "ck-svm", [[0.95, 0.85], [0.9, 0.9], [0.8, 0.7]]),
        ),
        seeds=(0, 1),
        test_size=0.2,
    )


def test_report_files_agree(tmp_path: Path) -> None:
    result = _result()
    written = write_report(result, tmp_path / "out")
    csv = pd.read_csv(written["csv"])
    assert list(csv.columns[:3]) == ["dataset", "kind", "method"]
    assert len(csv) == 4
    row = csv[(csv.dataset == "simulated") & (csv.method == "ck-svm")].iloc[0]
    assert row["mean"] == pytest.approx(np.mean([0.95, 0.85, 1.0]), abs=1e-6)  # CSV keeps 6 decimals
    assert row["std"] == pytest.approx(np.std([0.95, 0.85, 1.0], ddof=1), abs=1e-6)
    assert row["per_participant"] == "sub-A=0.9500;sub-B=0.8500;sub-C=1.0000"
    assert (row["n_participants"], row["n_seeds"]) == (3, 2)
    assert row["fit_seconds_mean"] == pytest.approx(0.25) and row["fit_seconds_total"] == pytest.approx(1.5)

    md = written["markdown"].read_text()
    assert md == markdown_table(written["csv"])
    lines = [line for line in md.splitlines() if line.startswith("| ")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header == ["Dataset", "RBF-SVM", "CK-SVM", "CNN-circular (ours)"]  # paper's order, ours last
    body = {cells[0]: cells[1:] for cells in ([c.strip() for c in line.strip("|").split("|")] for line in lines[1:6])}
    sim = next(k for k in body if k.startswith("simulated (SYNTHETIC)"))
    real = next(k for k in body if k.startswith("study 1 (real-world)"))
    for label, dataset in ((sim, "simulated"), (real, "study 1")):
        for method, cell in zip(["rbf-svm", "ck-svm", "cnn-circular"], body[label], strict=True):
            hit = csv[(csv.dataset == dataset) & (csv.method == method)]
            if hit.empty:
                assert cell == ""
                continue
            mean, std = (float(v) for v in re.fullmatch(r"(\S+) ± (\S+)", cell).groups())
            assert mean == pytest.approx(hit["mean"].iloc[0], abs=5e-5)
            assert std == pytest.approx(hit["std"].iloc[0], abs=5e-5)
    paper = body["Paper, simulated dataset (Table I)"]
    assert paper[1] == "0.9708 ± 0.0188" and paper[2] == ""
    assert body["Paper, real-world dataset (Table I)"][0] == "0.3708 ± 0.0219"

    for s in result.scores:
        stem = confusion_file_stem(s.dataset, s.method)
        assert (tmp_path / "out" / f"{stem}.png").stat().st_size > 1000
        conf = pd.read_csv(tmp_path / "out" / f"{stem}.csv", index_col="true")
        counts = conf.filter(like="pred_").to_numpy()
        np.testing.assert_array_equal(counts, s.confusion)
        np.testing.assert_allclose(conf["recall"], np.diag(counts) / counts.sum(axis=1), atol=5e-5)
        np.testing.assert_allclose(conf["precision"], np.diag(counts) / counts.sum(axis=0), atol=5e-5)
    assert confusion_file_stem("study 1", "ck-svm") == "confusion_study-1_ck-svm"


def test_markdown_follows_an_edited_csv(tmp_path: Path) -> None:
    csv = _result().table()
    csv.loc[0, "mean"] = 0.123456
    csv.to_csv(tmp_path / "classification.csv", index=False)
    assert "| 0.1235 ± " in markdown_table(tmp_path / "classification.csv")


def test_paper_numbers_are_table_one() -> None:
    assert [v[0] for v in PAPER_TABLE_I["simulated"].values()] == [0.7708, 0.7375, 0.7417, 0.8125, 0.9708]
    assert [round(v[0], 3) for v in PAPER_TABLE_I["real-world"].values()] == [0.371, 0.381, 0.568, 0.760, 0.908]


def _study(root: Path, simulated: bool | None, report_flag: bool | None = None) -> Path:
    root.mkdir()
    if simulated is not None:
        (root / "dataset_description.json").write_text(json.dumps({"name": "t", "simulated": simulated}))
    for i in (1, 2):
        calib = root / f"sub-P0{i}" / "calib"
        calib.mkdir(parents=True)
        X, y = grip_dataset(i, params=SMALL)
        np.savez(calib / f"sub-P0{i}_calib-windows.npz", X=X.astype(np.float32), y=y,
                 t_start=np.arange(len(y), dtype=float))
        if report_flag is not None:
            (calib / f"sub-P0{i}_calib-report.json").write_text(json.dumps({"simulated": report_flag}))
    return root


def test_load_calibration_sets(tmp_path: Path) -> None:
    sets = load_calibration_sets(_study(tmp_path / "real", simulated=False))
    assert sets.kind == "real-world"
    assert list(sets.participants) == ["sub-P01", "sub-P02"]
    X, y = sets.participants["sub-P01"]
    assert X.shape == (75, 45, 11, 5) and X.dtype == np.float64 and y.dtype == np.int64
    assert load_calibration_sets(_study(tmp_path / "sim", simulated=False, report_flag=True)).kind == "synthetic"
    assert load_calibration_sets(_study(tmp_path / "demo", simulated=True)).kind == "synthetic"
    assert load_calibration_sets(_study(tmp_path / "bare", simulated=None)).kind == "unknown"


def test_load_calibration_sets_errors(tmp_path: Path) -> None:
    with pytest.raises(StudyDataError, match=r"study folder '.*nowhere' does not exist"):
        load_calibration_sets(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(StudyDataError, match=r"no sub-<ID>/calib/sub-<ID>_calib-windows.npz"):
        load_calibration_sets(tmp_path / "empty")
    root = _study(tmp_path / "bad", simulated=False)
    bad = root / "sub-P02" / "calib" / "sub-P02_calib-windows.npz"
    np.savez(bad, X=np.zeros((4, 45, 11)), y=np.zeros(4, dtype=np.int64))
    with pytest.raises(StudyDataError, match=r"sub-P02_calib-windows.npz: X \(4, 45, 11\) and y \(4,\)"):
        load_calibration_sets(root)
    np.savez(bad, X=np.zeros((4, 45, 11, 5)), y=np.array([0, 1, 2, 7]))
    with pytest.raises(StudyDataError, match=r"y must be int labels 0..4, got values \[0, 1, 2, 7\]"):
        load_calibration_sets(root)
    (root / "dataset_description.json").write_text(json.dumps({"simulated": "no"}))
    with pytest.raises(StudyDataError, match=r"'simulated' is 'no', expected true or false"):
        load_calibration_sets(root)
