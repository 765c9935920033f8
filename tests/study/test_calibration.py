from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from interfaces.types import Intent, TactileFrame
from study.calibration import (
    HeadlessCalibrationUI,
    capture_calibration,
    capture_windows,
    load_model,
    prompt_timeline,
    run_calibration,
    train_and_report,
)
from study.errors import CalibrationError
from study.participant_sim import SimulatedParticipant
from study.protocol import load_protocol

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


@pytest.fixture(scope="module")
def spec():  # noqa: ANN201
    return dataclasses.replace(load_protocol(PILOT).calibration, samples_per_intent=8, cv_folds=4)


def test_timeline_follows_the_protocol(spec) -> None:  # noqa: ANN001
    slots = prompt_timeline(spec)
    assert len(slots) == 40 and slots[0].start == spec.countdown_s and slots[0].intent is Intent.TURN_LEFT
    assert slots[1].start - slots[0].end == spec.rest_between_samples_s
    assert slots[8].start - slots[7].end == spec.countdown_s  # next intent: a new countdown
    assert [s.sample for s in slots[:8]] == list(range(1, 9))


def test_capture_resamples_to_45_frames_by_time(spec) -> None:  # noqa: ANN001
    # a ramp whose value is the frame time, at an uneven ~50 Hz: resampling keeps value == time
    times = np.cumsum(np.r_[0.0, np.full(25_000, 0.02) + 0.003 * np.sin(np.arange(25_000))])
    frames = (TactileFrame(t, np.full((11, 5), t), i) for i, t in enumerate(times))
    ui = HeadlessCalibrationUI()
    X, y, t0 = capture_windows(frames, spec, ui)
    assert X.shape == (40, 45, 11, 5) and y.tolist() == sorted(y.tolist())
    slot = prompt_timeline(spec)[5]
    expected = slot.start + spec.window_s * np.arange(1, 46) / 45
    assert np.allclose(X[5, :, 0, 0], expected, atol=1e-4)
    assert t0[5] == pytest.approx(slot.start)
    assert ("turn_left", "ready", 1) in ui.prompts and ("stop", "recording", 8) in ui.prompts


def test_capture_keeps_the_lead_in_and_every_frame(spec) -> None:  # noqa: ANN001
    times = np.cumsum(np.r_[0.0, np.full(25_000, 0.02) + 0.003 * np.sin(np.arange(25_000))])
    frames = [TactileFrame(t, np.full((11, 5), t), i) for i, t in enumerate(times)]
    capture = capture_calibration(iter(frames), spec, HeadlessCalibrationUI())
    X, _, _ = capture_windows(iter(frames), spec, HeadlessCalibrationUI())
    np.testing.assert_array_equal(capture.X, X)
    slot = prompt_timeline(spec)[5]
    expected = slot.start - 0.4 + 0.4 * np.arange(1, 19) / 18  # the 0.4 s before the prompt, 45 Hz grid
    assert capture.lead_in.shape == (40, 18, 11, 5)
    assert np.allclose(capture.lead_in[5, :, 0, 0], expected, atol=1e-4)
    n = len(capture.stream_t)
    np.testing.assert_array_equal(capture.stream_t, times[:n])
    assert capture.stream_t[-1] >= prompt_timeline(spec)[-1].end and capture.stream_taxels.shape == (n, 11, 5)


def test_stream_ending_early_is_an_error(spec) -> None:  # noqa: ANN001
    frames = (TactileFrame(i * 0.02, np.zeros((11, 5)), i) for i in range(500))
    with pytest.raises(CalibrationError, match=r"ended after \d+ of 40 calibration windows"):
        capture_windows(frames, spec, HeadlessCalibrationUI())


def test_redo_one_intent_then_accept_and_save(spec, tmp_path: Path) -> None:  # noqa: ANN001
    person = SimulatedParticipant(0, seed=5)
    decisions = iter([("redo", "stop"), ("accept", None)])
    shown: list[tuple[float, np.ndarray]] = []  # what the experimenter saw at each attempt

    def decide(acc, conf, labels, attempt):  # noqa: ANN001, ANN202
        shown.append((acc, np.asarray(conf)))
        return next(decisions)

    opened: list[object] = []

    def open_source(intents):  # noqa: ANN001, ANN202
        opened.append(intents)
        return person.calibration_source(spec, intents)

    events: list[tuple[str, dict]] = []
    paths = {"windows": tmp_path / "w.npz", "model": tmp_path / "m.skops", "report": tmp_path / "r.json"}
    result = run_calibration(open_source, spec, HeadlessCalibrationUI(decide=decide), paths, simulated=True,
                             events=lambda kind, **f: events.append((kind, f)))
    assert opened == [None, [Intent.STOP]]
    steps = [f["step"] for _, f in events]
    assert steps == ["captured", "trained", "redo", "trained", "accepted"]
    assert [f["accuracy"] for _, f in events if f["step"] == "trained"] == [acc for acc, _ in shown]

    # The report is the accepted attempt's accuracy, as shown, and adds up.
    report = json.loads(paths["report"].read_text())
    assert report["redone_intents"] == ["stop"] and report["simulated"] is True
    confusion = np.asarray(report["confusion"])
    assert report["split"] == "paper" and report["accuracy"] == shown[-1][0] and np.array_equal(confusion, shown[-1][1])
    # The paper's split: 32 windows trained, 8 held out (stratified); the accuracy is the 8's, as shown.
    test = np.asarray(report["test_indices"])
    assert report["n_train"] == 32 and len(test) == confusion.sum() == 8
    assert confusion.sum(axis=1).tolist() == np.bincount(result.y[test], minlength=5).tolist()
    assert report["accuracy"] == pytest.approx(np.trace(confusion) / 8)
    rows = confusion.sum(axis=1)
    assert report["per_class_recall"] == pytest.approx(
        [d / n if n else None for d, n in zip(np.diag(confusion), rows, strict=True)]
    )
    # Honestly held out: the accepted model's predictions on exactly those 8 windows give the confusion.
    predicted = result.model.predict(result.X[test])
    assert np.mean(predicted == result.y[test]) == pytest.approx(report["accuracy"])
    assert report["accuracy"] > 0.2  # above chance
    assert report["grip_threshold"] > 0

    # The redo replaced the stop windows, and only those: their start times come from the redo's
    # own timeline (stop only), the others' from the first capture's.
    stop = result.y == Intent.STOP.label
    first = np.array([s.start for s in prompt_timeline(spec) if s.intent is not Intent.STOP])
    redo = np.array([s.start for s in prompt_timeline(spec, [Intent.STOP])])
    np.testing.assert_allclose(result.t_start[~stop] - result.t_start[0], first - first[0])
    np.testing.assert_allclose(result.t_start[stop] - result.t_start[stop][0], redo - redo[0])
    first_stop = min(s.start for s in prompt_timeline(spec) if s.intent is Intent.STOP)
    assert result.t_start[stop].max() < first_stop  # not the first capture's stop windows (from 57 s)

    # What was saved is what was accepted: the windows, and a model that predicts alike.
    with np.load(paths["windows"]) as data:
        assert np.array_equal(data["X"], result.X) and np.array_equal(data["y"], result.y)
        assert np.array_equal(data["t_start"], result.t_start)
        assert data["lead_in"].shape == (40, 18, 11, 5)
        # the raw stream of both captures, and which capture each window came from
        assert set(np.unique(data["stream_capture"])) == {0, 1}
        assert len(data["stream_t"]) == len(data["stream_taxels"]) == len(data["stream_capture"])
        stop = data["y"] == Intent.STOP.label
        assert np.all(data["window_capture"][stop] == 1) and np.all(data["window_capture"][~stop] == 0)
    assert result.X.shape == (40, 45, 11, 5)
    model = load_model(paths["model"])
    np.testing.assert_array_equal(model.predict(result.X), result.model.predict(result.X))


def test_abort(spec, tmp_path: Path) -> None:  # noqa: ANN001
    person = SimulatedParticipant(1, seed=5)
    ui = HeadlessCalibrationUI(decide=lambda *a: ("abort", None))
    paths = {"windows": tmp_path / "w.npz", "model": tmp_path / "m.skops", "report": tmp_path / "r.json"}
    with pytest.raises(CalibrationError, match="'abort' by the experimenter"):
        run_calibration(lambda i: person.calibration_source(spec, i), spec, ui, paths, simulated=True)
    assert not paths["report"].exists()


def test_a_responsive_protocol_trains_the_responsive_model_from_the_stable_calls(spec) -> None:  # noqa: ANN001
    from interfaces.tactile.controller import TactileController
    from interfaces.tactile.responsive import ResponsiveIntentModel

    protocol = load_protocol(PILOT.with_name("pilot-responsive.toml"))
    ours = dataclasses.replace(protocol.calibration, samples_per_intent=8, cv_folds=4)
    person = SimulatedParticipant(2, seed=5)
    X, y, _ = capture_windows(person.calibration_source(ours), ours, HeadlessCalibrationUI())
    model, report = train_and_report(X, y, ours)
    assert isinstance(model, ResponsiveIntentModel)
    assert report["tactile_model"] == "responsive" and report["lead_in"] is False
    assert 40 * 3 <= report["n_hold_windows"] <= 40 * 7
    assert np.asarray(report["confusion"]).sum() == report["n_hold_windows"]
    assert 0.0 <= report["accuracy"] <= 1.0 and len(report["temperatures"]) == 2
    # the protocol's split = "paper" is for the paper's model: the responsive one trains on all and says so
    assert ours.split == "paper" and report["split"] == "grouped-cv" and report["n_windows"] == 40
    assert "test_indices" not in report and "n_train" not in report
    assert report["accuracy"] == pytest.approx(model.cv_accuracy_)
    controller = TactileController(
        protocol.controller_config("tactile"), model, grip_threshold=report["grip_threshold"]
    )
    controller.start()
    steps = [controller.feed(f) for f in person.calibration_source(ours)]
    assert any(s is not None and s.emitted is not Intent.NEUTRAL for s in steps)
@pytest.fixture(scope="module")
def windows(spec):  # noqa: ANN001, ANN201
    person = SimulatedParticipant(2, seed=5)
    X, y, _ = capture_windows(person.calibration_source(spec, None), spec, HeadlessCalibrationUI())
    return X, y


def test_paper_split_trains_on_80_percent_and_scores_the_rest_as_evaluate_does(spec, windows) -> None:  # noqa: ANN001
    from analysis.evaluation import evaluate_participants
    from study.calibration import train_and_report

    X, y = windows
    model, report = train_and_report(X, y, spec, random_state=3)
    test = np.asarray(report["test_indices"])
    assert report["split"] == "paper" and report["n_train"] == 32 and len(test) == 8
    assert sorted(np.bincount(y[test], minlength=5).tolist()) == [1, 1, 2, 2, 2]  # stratified: 8 x 20 % = 1.6 each
    assert np.asarray(report["confusion"]).sum() == 8
    assert report["accuracy"] == pytest.approx(float(np.mean(model.predict(X[test]) == y[test])))
    # the same split and seed as `tacnav evaluate --seeds 1` would use for seed 3: the same accuracy
    result = evaluate_participants({"sub-X": (X.astype(np.float64), y)}, ["ck-svm"], [3], dataset="d", kind="synthetic")
    assert result.score("d", "ck-svm").per_participant[0] == pytest.approx(report["accuracy"])


def test_nested_cv_fits_on_all_windows_and_cross_validates(spec, windows) -> None:  # noqa: ANN001
    from study.calibration import train_and_report

    X, y = windows
    _, report = train_and_report(X, y, dataclasses.replace(spec, split="nested-cv"), random_state=0)
    assert report["split"] == "nested-cv" and report["cv_folds"] == 4 and "test_indices" not in report
    assert np.asarray(report["confusion"]).sum() == 40
