"""``tacnav evaluate`` end to end: the table, the paper's reference rows, the files."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from interfaces.tactile.skin import DEFAULT_SKIN, grip_dataset
from study.cli import main

SMALL = dataclasses.replace(DEFAULT_SKIN, n_per_intent=15)


def test_evaluate_synthetic(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "eval"
    code = main(["evaluate", "--datasets", "grip", "--methods", "rbf-svm", "--participants", "2",
                 "--seeds", "1", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0
    assert "grip (SYNTHETIC)" in printed and "real-world (" not in printed
    assert "paper's Table I, simulated" in printed and "paper's Table I, real-world" in printed
    assert "0.771 ± 0.058" in printed  # the paper's RBF-SVM, simulated
    assert str(out / "classification.csv") in printed.replace("\n", "")
    csv = pd.read_csv(out / "classification.csv")
    assert csv[["dataset", "kind", "method", "n_participants"]].values.tolist() == [["grip", "synthetic", "rbf-svm", 2]]
    assert f"{csv['mean'].iloc[0]:.3f} ± {csv['std'].iloc[0]:.3f}" in printed
    assert (out / "classification.md").is_file()
    assert (out / "confusion_grip_rbf-svm.png").is_file() and (out / "confusion_grip_rbf-svm.csv").is_file()
    settings = json.loads((out / "evaluation-settings.json").read_text())
    assert settings["seeds"] == [0] and settings["skin_params"]["rows"] == 11


def test_evaluate_recorded_study(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    study = tmp_path / "pilot"
    study.mkdir()
    (study / "dataset_description.json").write_text(json.dumps({"name": "pilot", "simulated": False}))
    for i in (1, 2):
        calib = study / f"sub-P0{i}" / "calib"
        calib.mkdir(parents=True)
        X, y = grip_dataset(10 + i, params=SMALL)
        np.savez(calib / f"sub-P0{i}_calib-windows.npz", X=X.astype(np.float32), y=y)
    out = tmp_path / "eval"
    code = main(["evaluate", "--datasets", "--data", str(study), "--methods", "rbf-svm", "--seeds", "1",
                 "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0
    assert "recorded:pilot (real-world)" in printed
    csv = pd.read_csv(out / "classification.csv")
    assert csv[["dataset", "kind", "n_participants"]].values.tolist() == [["recorded:pilot", "real-world", 2]]
    assert "sub-P01=" in csv["per_participant"].iloc[0]
    assert (out / "confusion_recorded-pilot_rbf-svm.png").is_file()


def _recorded_study(root: Path, per_intent: dict[str, int]) -> Path:
    """A real-world study folder with each participant's calibration windows (``per_intent`` windows each)."""
    root.mkdir()
    (root / "dataset_description.json").write_text(json.dumps({"name": root.name, "simulated": False}))
    for i, (pid, n) in enumerate(per_intent.items()):
        calib = root / pid / "calib"
        calib.mkdir(parents=True)
        X, y = grip_dataset(20 + i, params=dataclasses.replace(DEFAULT_SKIN, n_per_intent=n))
        np.savez(calib / f"{pid}_calib-windows.npz", X=X.astype(np.float32), y=y)
    return root


def test_evaluate_one_recorded_participant(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    study = _recorded_study(tmp_path / "pilot", {"sub-P01": 15})
    out = tmp_path / "eval"
    assert main(["evaluate", "--datasets", "--data", str(study), "--methods", "rbf-svm", "--seeds", "1",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    csv = pd.read_csv(out / "classification.csv")
    assert csv["n_participants"].tolist() == [1] and csv["std"].isna().all()  # no spread from one participant
    assert f"{csv['mean'].iloc[0]:.3f} (n=1, no SD)" in printed and "± 0.000" not in printed
    assert f"{csv['mean'].iloc[0]:.4f} (n=1, no SD)" in (out / "classification.md").read_text()


def test_evaluate_leaves_out_a_participant_with_too_few_windows(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    # 4 windows per intent: 20 % of 4 is under one test window
    study = _recorded_study(tmp_path / "pilot", {"sub-P01": 15, "sub-P02": 4})
    out = tmp_path / "eval"
    assert main(["evaluate", "--datasets", "--data", str(study), "--methods", "rbf-svm", "--seeds", "1",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out.replace("\n", "")
    reason = "4 windows of intent 0 are too few for a stratified 80%/20% split with CV inside"
    assert f"sub-P02 not evaluated: {reason}" in printed
    csv = pd.read_csv(out / "classification.csv")
    assert csv["n_participants"].tolist() == [1] and csv["per_participant"].iloc[0].startswith("sub-P01=")
    assert json.loads((out / "evaluation-settings.json").read_text())["excluded_participants"] == {"sub-P02": reason}
    assert f"sub-P02 of {study} not evaluated: {reason}" in (out / "classification.md").read_text()


def test_evaluate_refuses_when_no_participant_can_be_split(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    study = _recorded_study(tmp_path / "pilot", {"sub-P01": 3})
    assert main(["evaluate", "--datasets", "--data", str(study), "--methods", "rbf-svm",
                 "--out", str(tmp_path / "eval")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tacnav evaluate: error: nothing to evaluate: no participant of ")
    assert "has enough calibration windows for the split (1 left out, see above)" in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--methods", "svm"], r"unknown method\(s\) \['svm'\]"),
        (["--seeds", "0"], r"--seeds must be at least 1, got 0"),
        (["--datasets"], r"nothing to evaluate"),
        (["--datasets", "--data", "nowhere"], r"study folder 'nowhere' does not exist"),
    ],
)
def test_evaluate_bad_arguments(argv: list[str], message: str, tmp_path: Path,
                                capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", *argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tacnav evaluate: error: ")
    assert re.search(message, err), err


def test_default_methods_skip_the_cnn_without_torch(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "torch" else real(name, *a))
    monkeypatch.setattr("study.commands.evaluate.DEFAULT_METHODS", ("rbf-svm", "cnn", "cnn-circular"))
    assert main(["evaluate", "--datasets", "grip", "--participants", "2", "--seeds", "1",
                 "--out", str(tmp_path)]) == 0
    assert 'skipping cnn and cnn-circular (pip install "tacnav[cnn]")' in capsys.readouterr().out
    assert pd.read_csv(tmp_path / "classification.csv")["method"].tolist() == ["rbf-svm"]
