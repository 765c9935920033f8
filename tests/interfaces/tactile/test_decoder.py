"""Streaming decoder: time-based resampling, the 100 ms hop, gaps, scores, a trained CK-SVM."""

from __future__ import annotations

import numpy as np
import pytest

from interfaces.tactile import GripModel, grip_dataset, make_intent_classifier
from interfaces.tactile.decoder import StreamingDecoder, resample_window
from interfaces.tactile.output_filter import HysteresisFilter, UnanimousFilter
from interfaces.tactile.sim_source import SimulatedTactileSource, intent_at
from interfaces.types import Intent, TactileFrame


class ByPressure:
    """A hand-made classifier: label = 3 (stop) when the window's mean pressure > 0.5, else 4.

    Records the shape of every window it is given.
    """

    classes_ = np.arange(5)

    def __init__(self) -> None:
        self.shapes: list[tuple[int, ...]] = []

    def predict(self, X: np.ndarray) -> np.ndarray:
        self.shapes.append(X.shape)
        return np.array([3 if X.mean() > 0.5 else 4])

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        scores = np.zeros((1, 5))
        scores[0, 3 if X.mean() > 0.5 else 4] = 4.0
        return scores


def frames(times: np.ndarray, value: float | np.ndarray = 0.0) -> list[TactileFrame]:
    vals = np.broadcast_to(np.asarray(value, dtype=float), times.shape)
    return [TactileFrame(float(t), np.full((11, 5), v), i) for i, (t, v) in enumerate(zip(times, vals, strict=True))]


def test_resample_45_hz_second_is_identity() -> None:
    times = np.arange(46) / 45.0  # 0 .. 1 s, 46 frames
    data = np.random.default_rng(0).normal(size=(46, 11, 5))
    out = resample_window(times, data, times[-1], 1.0, 45)
    np.testing.assert_allclose(out, data[1:], atol=1e-12)


def test_resample_is_exact_for_a_linear_ramp_at_50_hz() -> None:
    times = np.arange(0.0, 1.3, 1 / 50.0)
    data = np.broadcast_to((2.0 * times + 1.0)[:, None, None], (times.size, 11, 5))
    end = times[-1]
    out = resample_window(times, data, end, 1.0, 45)
    grid = end - 1.0 + np.arange(1, 46) / 45.0
    np.testing.assert_allclose(out[:, 4, 2], 2.0 * grid + 1.0, atol=1e-12)
    assert out.shape == (45, 11, 5)


@pytest.mark.parametrize("rate_hz", [46.0, 50.0, 53.0])
def test_steps_every_100_ms_whatever_the_rate(rate_hz: float) -> None:
    clf = ByPressure()
    dec = StreamingDecoder(clf, UnanimousFilter(7))
    steps = [s for f in frames(np.arange(0.0, 4.0, 1 / rate_hz)) if (s := dec.push(f)) is not None]
    t = np.array([s.t for s in steps])
    assert t[0] == pytest.approx(1.0, abs=1 / rate_hz)  # first step once a full window is in
    assert len(steps) == pytest.approx(31, abs=1)  # 1.0 .. 4.0 s every 0.1 s
    assert np.all(np.abs(np.diff(t) - 0.1) <= 1 / rate_hz + 1e-9)
    assert set(clf.shapes) == {(1, 45, 11, 5)}


def test_filter_sees_every_step() -> None:
    dec = StreamingDecoder(ByPressure(), UnanimousFilter(7))
    times = np.arange(0.0, 3.0, 0.02)
    steps = [s for f in frames(times, np.where(times > 1.5, 1.0, 0.0)) if (s := dec.push(f))]
    raws = [s.raw for s in steps]
    emitted = [s.emitted for s in steps]
    first_stop = raws.index(Intent.STOP)
    assert emitted.index(Intent.STOP) == first_stop + 6  # the seventh agreeing prediction
    assert steps[-1].buffer == (Intent.STOP,) * 7


def test_hole_in_the_window_is_not_classified() -> None:
    dec = StreamingDecoder(ByPressure(), UnanimousFilter(7), max_gap_s=0.2)
    times = np.concatenate([np.arange(0.0, 1.5, 0.02), np.arange(1.8, 3.5, 0.02)])
    steps = {round(s.t, 2) for f in frames(times) if (s := dec.push(f))}
    assert not any(1.8 <= t < 2.8 for t in steps)  # every window containing the 0.3 s hole
    assert any(t >= 2.8 for t in steps)
    assert dec.skipped_steps > 0


def test_scores_reach_a_score_filter() -> None:
    dec = StreamingDecoder(ByPressure(), HysteresisFilter(alpha=1.0))
    steps = [s for f in frames(np.arange(0.0, 1.5, 0.02), 1.0) if (s := dec.push(f))]
    assert steps[0].scores is not None and steps[0].scores.shape == (5,)
    assert steps[0].raw is Intent.STOP and steps[0].emitted is Intent.STOP


def test_bad_frames_are_refused() -> None:
    dec = StreamingDecoder(ByPressure(), UnanimousFilter(7))
    dec.push(TactileFrame(1.0, np.zeros((11, 5)), 0))
    with pytest.raises(ValueError, match="non-finite"):
        dec.push(TactileFrame(1.1, np.full((11, 5), np.nan), 1))
    with pytest.raises(ValueError, match=r"shape \(5, 11\)"):
        dec.push(TactileFrame(1.2, np.zeros((5, 11)), 2))
    with pytest.raises(ValueError, match="not after"):
        dec.push(TactileFrame(0.5, np.zeros((11, 5)), 3))
    with pytest.raises(ValueError, match="window_samples=1"):
        StreamingDecoder(ByPressure(), UnanimousFilter(7), window_samples=1)


def test_trained_ck_svm_decodes_a_simulated_stream() -> None:
    """The decoder with the real classifier on a 50 Hz stream of held intents, 2 % clock drift."""
    participant = 4
    X, y = grip_dataset(participant)
    clf = make_intent_classifier("ck-svm", random_state=0).fit(X, y)
    model = GripModel.for_participant(np.random.default_rng([participant, 0x6772]))
    schedule = [(0.0, Intent.NEUTRAL), (3.0, Intent.TURN_LEFT), (7.0, Intent.STOP), (11.0, Intent.TURN_RIGHT)]
    source = SimulatedTactileSource(model, schedule, 15.0, seed=1, drift=0.02, jitter_s=0.003)
    dec = StreamingDecoder(clf, UnanimousFilter(7))
    steps = [s for f in source if (s := dec.push(f))]
    settled = [s for s in steps if s.t - max(st for st, _ in schedule if st <= s.t) > 1.2]
    accuracy = np.mean([s.raw is intent_at(schedule, s.t) for s in settled])
    assert accuracy > 0.8
    emitted = {s.emitted for s in steps}
    assert {Intent.TURN_LEFT, Intent.STOP, Intent.TURN_RIGHT} <= emitted
