"""The responsive model: fit on calibration windows, calibrated scores, saving, the decoder it feeds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sklearn.base import clone

from interfaces.tactile.controller import TactileConfig, TactileController, grip_threshold_from_calibration
from interfaces.tactile.decoder import StreamingDecoder
from interfaces.tactile.evidence import EvidenceFilter
from interfaces.tactile.output_filter import UnanimousFilter
from interfaces.tactile.persistence import load_classifier, save_classifier
from interfaces.tactile.responsive import ResponsiveIntentModel
from interfaces.tactile.skin import grip_dataset, participant_grip
from interfaces.types import Intent, TactileFrame

L, N = Intent.TURN_LEFT, Intent.NEUTRAL


@pytest.fixture(scope="module")
def calibration() -> tuple[np.ndarray, np.ndarray]:
    X, y = grip_dataset(3)
    keep = np.concatenate([np.flatnonzero(y == c)[:12] for c in range(5)])  # 12 recordings per intent
    return X[keep], y[keep]


@pytest.fixture(scope="module")
def model(calibration: tuple[np.ndarray, np.ndarray]) -> ResponsiveIntentModel:
    X, y = calibration
    return ResponsiveIntentModel(random_state=0, switches_per_pair=3).fit(X, y)


def test_fit_learns_both_classifiers_and_calibrated_probabilities(model: ResponsiveIntentModel) -> None:
    # sub-windows end every 6 frames from frame 45 back to where the press is formed (neutral: frame 15):
    # seven at most (down to frame 9, a press formed at once), fewer where the press forms late
    assert 60 * 3 <= model.n_hold_windows_ <= 60 * 7
    assert 0.0 < model.cv_accuracy_ <= 1.0 and 0.0 < model.change_cv_accuracy_ <= 1.0
    assert model.confusion_.sum() == model.n_hold_windows_
    assert all(t > 0 for t in model.temperatures_)
    assert model.window_samples == 27 and model.n_scores == 11


def test_decision_function_is_two_probability_vectors(model: ResponsiveIntentModel, calibration) -> None:  # type: ignore[no-untyped-def]
    X, y = calibration
    s = model.decision_function(X)
    assert s.shape == (len(y), 11)
    np.testing.assert_allclose(s[:, :5].sum(axis=1), 1.0)
    np.testing.assert_allclose(s[:, 5:].sum(axis=1), 1.0)
    np.testing.assert_array_equal(model.predict(X), s[:, :5].argmax(axis=1))
    assert np.mean(model.predict(X) == y) > 0.6  # the end of each recording is a held intent


def test_fit_uses_the_lead_in_as_the_hand_before_the_press(calibration) -> None:  # type: ignore[no-untyped-def]
    X, y = calibration
    lead = np.repeat(X[:, :1], 18, axis=1)  # the first frame held for 0.4 s
    m = ResponsiveIntentModel(random_state=0, switches_per_pair=1).fit(X, y, lead_in=lead)
    assert m.decision_function(X[:2]).shape == (2, 11)
    with pytest.raises(ValueError, match=r"T >= 18"):
        ResponsiveIntentModel(random_state=0).fit(X, y, lead_in=lead[:, :5])


def test_bad_input_is_refused_with_the_shape_named(model: ResponsiveIntentModel, calibration) -> None:  # type: ignore[no-untyped-def]
    X, y = calibration
    with pytest.raises(ValueError, match=r"T >= 27"):
        model.decision_function(X[:, :20])
    with pytest.raises(ValueError, match="labels must be"):
        ResponsiveIntentModel().fit(X, y[:-1])
    with pytest.raises(ValueError, match="NaN or inf"):
        ResponsiveIntentModel().fit(np.full_like(X, np.nan), y)


def test_clone_and_save_round_trip(model: ResponsiveIntentModel, calibration, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    X, _ = calibration
    assert clone(model).get_params() == model.get_params()
    save_classifier(model, tmp_path / "m.skops")
    back = load_classifier(tmp_path / "m.skops")
    np.testing.assert_allclose(back.decision_function(X[:5]), model.decision_function(X[:5]))


def test_decoder_refuses_a_model_its_filter_cannot_read(model: ResponsiveIntentModel, calibration) -> None:  # type: ignore[no-untyped-def]
    from interfaces.tactile import make_intent_classifier

    X, y = calibration
    paper = make_intent_classifier("ck-svm", random_state=0).set_params(
        svm__deltas=(1.0,), svm__gamma_factors=(1.0,), svm__Cs=(10.0,)
    ).fit(X, y)
    with pytest.raises(ValueError, match="reads 11 scores per step but the model gives 5"):
        StreamingDecoder(paper, EvidenceFilter())
    with pytest.raises(ValueError, match="window_samples = 20 is shorter than the 27 frames"):
        StreamingDecoder(model, EvidenceFilter(), window_samples=20)
    StreamingDecoder(model, UnanimousFilter())  # a label filter reads predict(): allowed


def stream(intents: list[tuple[float, Intent | None]], duration: float, seed: int) -> list[TactileFrame]:
    return list(participant_grip(3).stream(intents, duration, seed))


def test_controller_turns_then_a_released_grip_halts_at_once_and_nothing_resumes(
    model: ResponsiveIntentModel, calibration  # type: ignore[no-untyped-def]
) -> None:
    X, _ = calibration
    config = TactileConfig.from_mapping({"model": "responsive", "output_filter": "evidence"})
    ctl = TactileController(config, model, grip_threshold=grip_threshold_from_calibration(X))
    ctl.start()
    frames = stream([(0.0, N), (1.5, L), (6.0, None), (7.0, N)], 10.0, 11)
    turning_at = released_at = None
    emitted_after_regrip: list[Intent] = []
    for frame in frames:
        step = ctl.feed(frame)
        v = ctl.poll(frame.t)
        if turning_at is None and v.angular > 0:
            turning_at = frame.t
        if frame.t >= 6.0 and released_at is None and v == v.ZERO:
            released_at = frame.t
        if frame.t >= 7.0 and step is not None:
            emitted_after_regrip.append(step.emitted)
        if released_at is not None and frame.t < 7.0:
            assert v == v.ZERO
    assert turning_at is not None and turning_at < 4.0  # the held turn came through
    # the hand lifts over the skin's 0.2 s rise time, then grip_release_s below the threshold halts
    assert released_at is not None and released_at - 6.0 <= 0.2 + config.grip_release_s + 0.05
    assert emitted_after_regrip and L not in emitted_after_regrip  # the old belief was forgotten
