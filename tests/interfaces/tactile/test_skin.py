"""The simulated skin: shapes, seeding, physics that the evaluation relies on."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from interfaces.tactile.skin import (
    DEFAULT_SKIN,
    GripModel,
    SimulatedSkin,
    SkinParams,
    grip_dataset,
    paper_base_patterns,
    paper_dataset,
    paper_envelope,
    total_pressure,
)
from interfaces.types import Intent


def test_paper_dataset_shape_and_labels() -> None:
    X, y = paper_dataset(0)
    assert X.shape == (200, 45, 11, 5)
    assert np.bincount(y).tolist() == [40] * 5


#: The paper-style set without its time course: a pattern constant over the window.
STATIC = dataclasses.replace(
    DEFAULT_SKIN, paper_onset_max_s=0.0, paper_rise_min_s=0.0, paper_rise_max_s=0.0, paper_force_fluct_std=0.0
)


def _best_shift(frame: np.ndarray, pattern: np.ndarray) -> list[int]:
    return [s for s in range(-3, 4) if np.allclose(frame, np.roll(pattern, s, axis=0))]


def test_paper_dataset_is_shifted_base_patterns() -> None:
    quiet = dataclasses.replace(STATIC, paper_noise_std=0.0, paper_trial_noise_std=0.0, n_per_intent=10)
    X, y = paper_dataset(1, quiet)
    base = paper_base_patterns(quiet)
    shifts = []
    for window, label in zip(X, y, strict=True):
        found = _best_shift(window[0], base[label])
        assert found, "every noise-free window is a rolled base pattern"
        np.testing.assert_array_equal(window, np.broadcast_to(window[0], window.shape))  # constant in time
        shifts.append(found[0])
    assert len(set(shifts)) > 3  # shifts really vary


def test_paper_press_is_the_pattern_times_a_force_envelope() -> None:
    quiet = dataclasses.replace(DEFAULT_SKIN, paper_noise_std=0.0, paper_trial_noise_std=0.0, n_per_intent=10)
    X, y = paper_dataset(1, quiet)
    base = paper_base_patterns(quiet)
    for window, label in zip(X, y, strict=True):
        np.testing.assert_array_equal(window[0], 0.0)  # the press starts from rest
        peak = int(np.argmax(np.abs(window).sum(axis=(1, 2))))
        (s,) = _best_shift(window[peak] / window[peak].max() * base[label].max(), base[label])
        pattern = np.roll(base[label], s, axis=0)
        envelope = window.sum(axis=(1, 2)) / pattern.sum()
        np.testing.assert_allclose(window, envelope[:, None, None] * pattern[None], atol=1e-12)


def test_paper_envelope_ramps_up_then_fluctuates_slowly() -> None:
    p = DEFAULT_SKIN
    a = paper_envelope(2000, np.random.default_rng(0), p)
    assert a.shape == (2000, p.window_frames)
    assert (a >= 0.0).all()
    np.testing.assert_array_equal(a[:, 0], 0.0)
    settled = a[:, int(np.ceil((p.paper_onset_max_s + p.paper_rise_max_s) * p.rate_hz)):]
    assert abs(settled.mean() - 1.0) < 0.02
    assert 0.5 * p.paper_force_fluct_std < settled.std() < 1.5 * p.paper_force_fluct_std
    d = settled - settled.mean(axis=1, keepdims=True)
    lag1 = (d[:, 1:] * d[:, :-1]).sum() / (d * d).sum()
    assert lag1 > 0.6  # slow (a few Hz at 45 Hz), not white frame-to-frame noise
    np.testing.assert_array_equal(paper_envelope(5, np.random.default_rng(0), STATIC), 1.0)


def test_paper_pattern_shows_in_the_time_series_covariance() -> None:
    """What a covariance classifier (MDCM) needs: the window's main direction of variation is its pattern."""

    def alignment(params: SkinParams) -> float:
        X, y = paper_dataset(3, params)
        base = paper_base_patterns(params)
        cosines = []
        for window, label in zip(X, y, strict=True):
            top = np.linalg.eigh(np.cov(window.reshape(len(window), -1).T))[1][:, -1]
            pattern = base[label] / np.linalg.norm(base[label])
            cosines.append(max(abs(top @ np.roll(pattern, s, axis=0).ravel()) for s in range(-3, 4)))
        return float(np.median(cosines))

    assert alignment(DEFAULT_SKIN) > 0.8
    assert alignment(STATIC) < 0.4  # a constant pattern plus white noise: the covariance does not see it


def test_seeded() -> None:
    np.testing.assert_array_equal(paper_dataset(5)[0], paper_dataset(5)[0])
    assert not np.array_equal(paper_dataset(5)[0], paper_dataset(6)[0])
    np.testing.assert_array_equal(grip_dataset(2)[0], grip_dataset(2)[0])


def test_grip_dataset_shape_and_floor() -> None:
    X, y = grip_dataset(3)
    assert X.shape == (200, 45, 11, 5)
    assert y.tolist() == sorted(y.tolist())
    assert X.min() >= 0.0
    assert np.isfinite(X).all()


def test_participants_differ() -> None:
    a = GripModel.for_participant(1).pressure_map(Intent.STOP)
    b = GripModel.for_participant(2).pressure_map(Intent.STOP)
    assert not np.allclose(a, b)


def test_params_are_frozen_and_reportable() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError, match="cannot assign to field 'noise_std'"):
        DEFAULT_SKIN.noise_std = 1.0  # type: ignore[misc]
    assert dataclasses.asdict(SkinParams())["rows"] == 11


def test_palm_contact_in_every_touching_state() -> None:
    model = GripModel.for_participant(4)
    palm = model.patches[Intent.NEUTRAL][0]
    for intent in Intent:
        assert model.patches[intent][0] == palm


def test_rotation_turns_the_map() -> None:
    model = GripModel.for_participant(0)
    rng = np.random.default_rng(0)
    hold = model.draw_hold(rng)
    hold_turned = dataclasses.replace(hold, rotation=hold.rotation + 2.0)
    np.testing.assert_allclose(
        model.pressure_map(Intent.TURN_LEFT, hold_turned),
        np.roll(model.pressure_map(Intent.TURN_LEFT, hold), 2, axis=0),
        atol=1e-12,
    )


def test_stream_follows_the_schedule() -> None:
    model = GripModel.for_participant(7)
    schedule = [(0.5, Intent.NEUTRAL), (1.5, Intent.STOP), (3.0, None)]
    frames = list(model.stream(schedule, 4.0, seed=1, t0=10.0))
    assert len(frames) == 180
    assert frames[0].t == 10.0 and frames[1].seq == 1
    assert frames[1].taxels.shape == (11, 5)
    totals = np.array([total_pressure(f.taxels) for f in frames])
    released = np.r_[totals[:20], totals[150:]]
    held = totals[50:130]
    assert released.max() < 0.3 * held.min()


def test_frame_blends_with_rise_time() -> None:
    quiet = dataclasses.replace(DEFAULT_SKIN, noise_std=0.0, tremor_std=0.0, crosstalk=0.0)
    model = GripModel.for_participant(3, quiet)
    rng = np.random.default_rng(0)
    start = model.frame(Intent.STOP, 0.0, rng, previous=None)
    done = model.frame(Intent.STOP, quiet.rise_time_s, rng, previous=None)
    np.testing.assert_allclose(start, 0.0)
    np.testing.assert_allclose(done, model.pressure_map(Intent.STOP))


def test_total_pressure() -> None:
    assert total_pressure(np.ones((11, 5))) == 55.0
    assert total_pressure(np.ones((3, 11, 5))).tolist() == [55.0] * 3
    with pytest.raises(ValueError, match=r"shape \(\.\.\., rows, cols\), got shape \(5,\)"):
        total_pressure(np.ones(5))


def test_simulated_skin_source() -> None:
    skin = SimulatedSkin(GripModel.for_participant(1), [(0.0, Intent.NEUTRAL)], 1.0, seed=0)
    frames = []
    for frame in skin:
        frames.append(frame)
        if len(frames) == 10:
            skin.close()
    assert len(frames) == 10
    assert list(skin) == []


def test_the_skin_module_re_exports_both_generators_from_their_own_modules() -> None:
    from interfaces.tactile import skin, skin_grip, skin_paper, skin_params

    assert skin.GripModel is skin_grip.GripModel and skin.paper_dataset is skin_paper.paper_dataset
    assert skin.SkinParams is skin_params.SkinParams and sorted(skin.__all__) == skin.__all__
