"""Simulated tactile source: rate, drift, schedule, real-time pacing, wire encoding."""

from __future__ import annotations

import numpy as np
import pytest

from interfaces.clock import MonotonicClock
from interfaces.tactile.sim_source import (
    SimulatedTactileSource,
    encode_frames,
    intent_at,
    random_schedule,
    sim_tare,
    to_counts,
)
from interfaces.tactile.skin import participant_grip, total_pressure
from interfaces.tactile.wire import decode_all
from interfaces.types import Intent, TactileSource

MODEL = participant_grip(5)
SCHEDULE = [(0.0, None), (0.5, Intent.STOP), (1.5, None)]


def test_fifty_hz_stamps_and_schedule() -> None:
    frames = list(SimulatedTactileSource(MODEL, SCHEDULE, 2.0, seed=0, t0=10.0))
    t = np.array([f.t for f in frames])
    assert len(frames) == 100
    np.testing.assert_allclose(np.diff(t), 0.02)
    assert t[0] == 10.0
    totals = np.array([total_pressure(f.taxels) for f in frames])
    held = totals[(t >= 10.8) & (t < 11.5)]
    off = totals[(t < 10.5) | (t >= 11.8)]
    assert held.min() > 2 * off.max()  # the hand is on the handle only while an intent is held
    assert [f.seq for f in frames] == list(range(100))


def test_drift_and_jitter_keep_time_increasing() -> None:
    src = SimulatedTactileSource(MODEL, SCHEDULE, 2.0, seed=1, drift=0.04, jitter_s=0.004)
    t = np.array([f.t for f in src])
    assert np.all(np.diff(t) > 0)
    assert t[-1] == pytest.approx(99 / (50 * 1.04), abs=0.01)  # the board's clock runs 4 % fast


def test_real_time_pacing_and_close() -> None:
    src = SimulatedTactileSource(MODEL, SCHEDULE, 2.0, seed=2, realtime=True)
    assert isinstance(src, TactileSource)
    before = MonotonicClock().now()
    frames = []
    for frame in src:
        frames.append(frame)
        if len(frames) == 11:
            src.close()
    after = MonotonicClock().now()
    assert len(frames) == 11
    # Stamped on the monotonic clock when yielded, and never ahead of the 50 Hz schedule
    # (lower bounds only: a loaded machine makes frames later, never earlier).
    stamps = np.array([f.t for f in frames])
    assert before <= stamps[0] and stamps[-1] <= after
    assert np.all(stamps >= before + 0.02 * np.arange(11) - 1e-9)


def test_wire_round_trip_through_the_sim_tare() -> None:
    frames = list(SimulatedTactileSource(MODEL, SCHEDULE, 1.0, seed=3))
    data = b"".join(b for _, b in encode_frames(frames))
    raw, stats = decode_all(data, "binary")
    assert stats.frames == 50 and stats.dropped == 0
    tare = sim_tare()
    for f, r in zip(frames, raw, strict=True):
        np.testing.assert_allclose(tare.apply(r.values), f.taxels, atol=0.5 / 1000 + 1e-12)
    counts = to_counts(np.full((11, 5), 10.0))
    assert counts.max() == 4095  # clipped to the 12-bit range


def test_random_schedule() -> None:
    schedule = random_schedule(120.0, seed=0, min_hold_s=2.0, max_hold_s=4.0)
    starts = [s for s, _ in schedule]
    intents = [i for _, i in schedule]
    assert starts[0] == 0.0 and intents[0] is Intent.NEUTRAL
    holds = np.diff(starts[1:])
    assert holds.min() >= 2.0 and holds.max() <= 4.0
    assert all(a is not b for a, b in zip(intents, intents[1:], strict=False))
    assert intent_at(schedule, starts[3] + 0.01) is intents[3]
    with pytest.raises(ValueError, match="hold range"):
        random_schedule(10.0, min_hold_s=3.0, max_hold_s=1.0)


def test_bad_parameters_are_named() -> None:
    with pytest.raises(ValueError, match="rate 0"):
        SimulatedTactileSource(MODEL, SCHEDULE, 1.0, rate_hz=0)
    with pytest.raises(ValueError, match="jitter 0.5"):
        SimulatedTactileSource(MODEL, SCHEDULE, 1.0, jitter_s=0.5)
