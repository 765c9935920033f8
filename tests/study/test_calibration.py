from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from interfaces.types import Intent, TactileFrame
from study.calibration import HeadlessCalibrationUI, capture_windows, load_model, prompt_timeline, run_calibration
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
    assert [f["cv_accuracy"] for _, f in events if f["step"] == "trained"] == [acc for acc, _ in shown]

    # The report is the accepted attempt's cross-validation, as shown, and adds up.
    report = json.loads(paths["report"].read_text())
    assert report["redone_intents"] == ["stop"] and report["simulated"] is True
    confusion = np.asarray(report["confusion"])
    assert report["cv_accuracy"] == shown[-1][0] and np.array_equal(confusion, shown[-1][1])
    assert confusion.sum(axis=1).tolist() == [spec.samples_per_intent] * 5  # every window predicted once
    assert report["cv_accuracy"] == pytest.approx(np.trace(confusion) / 40)
    assert report["per_class_recall"] == pytest.approx((np.diag(confusion) / 8).tolist())
    # Well above chance (0.2; 0.825 measured), and honestly held out: below the accepted model's
    # accuracy on its own training windows (1.0 here), which a resubstitution estimate would report.
    training = float(np.mean(result.model.predict(result.X) == result.y))
    assert 0.6 < report["cv_accuracy"] < training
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
