"""The stream bench: its random hold schedule and its scoring, on a hand-made stream scored by hand."""

from __future__ import annotations

import numpy as np
import pytest

from interfaces.types import Intent
from study.bench import SUITES
from study.bench.stream import Steps, bench_schedule, score_stream, summarise

L, R, S, X, N = Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP, Intent.STOP, Intent.NEUTRAL


def test_the_stream_suite_is_registered() -> None:
    assert SUITES["stream"] == "study.bench.stream"


def test_bench_schedule_holds_change_and_the_hand_regrips() -> None:
    schedule, regrips = bench_schedule(300.0, np.random.default_rng(4))
    starts = np.array([s for s, _ in schedule])
    assert starts[0] == 0.0 and np.all(np.diff(starts) > 0) and starts[-1] < 300.0
    assert regrips[0] == 0.0 and len(regrips) >= 300.0 / 42.0
    for (start, intent), (end, following) in zip(schedule, schedule[1:], strict=False):
        if intent is None:  # hand off the handle 0.5 to 1 s, then a re-grip with 2 s of neutral
            assert 0.5 <= end - start <= 1.0 and following is N and end in regrips
        elif start in regrips:
            assert intent is N and end - start == pytest.approx(2.0)
        elif following is not None:
            assert 2.0 <= end - start <= 6.0 and following is not intent


@pytest.mark.parametrize("seed", range(12))
def test_bench_schedule_never_cuts_a_command_hold_at_the_stream_end(seed: int) -> None:
    duration = 60.0
    schedule, _ = bench_schedule(duration, np.random.default_rng(seed))
    ends = [s for s, _ in schedule[1:]] + [duration]
    for (start, intent), end in zip(schedule, ends, strict=True):
        if intent is not None and intent is not N:
            assert 2.0 <= end - start <= 6.0, (start, intent, end)


def test_score_stream_by_hand() -> None:
    schedule = [(0.0, N), (2.0, L), (5.0, X), (7.0, None), (7.5, N), (9.5, R)]
    regrips = [0.0, 7.5]
    t = 0.05 + 0.1 * np.arange(120)  # steps at 0.05 .. 11.95 s, away from every boundary
    held = np.select([t < 2, t < 5, t < 7, t < 7.5, t < 9.5], [N.label, L.label, X.label, -1, N.label], R.label)
    emitted = np.full(t.shape, N.label)
    emitted[(t >= 2.4) & (t < 5.0)] = L.label  # the turn 0.45 s after its hold starts
    emitted[(t >= 5.2) & (t < 7.0)] = X.label  # the stop 0.25 s after
    emitted[(t >= 8.0) & (t < 8.3)] = S.label  # never held: one false motion command, 3 steps
    emitted[(t >= 10.0) & (t < 10.2)] = X.label  # a false stop; the right turn is never emitted
    raw = np.where(held < 0, N.label, held)
    raw[(t > 4.0) & (t < 4.2)] = R.label  # two wrong classifier steps inside the steady turn
    halted = (t >= 7.0) & (t < 7.5)  # the hand off the handle
    steps = Steps(t, raw, emitted, halted)
    score = score_stream(steps, schedule, regrips, 12.0)
    assert score["latencies"] == pytest.approx([0.45, 0.25, 2.5])  # the missed turn counts its whole length
    assert score["stop_latencies"] == pytest.approx([0.25]) and score["missed"] == 1
    assert score["false_motion"] == 1 and score["false_stops"] == 1 and score["unsupported_motion_steps"] == 3
    # steady: 1.2 s into a hold and 2.5 s after a re-grip: turn 3.25..4.95, stop 6.25..6.95, right 10.75..11.95
    assert score["steady_steps"] == 18 + 8 + 13
    assert score["steady_raw_correct"] == 39 - 2 and score["steady_emitted_correct"] == 18 + 8
    assert score["live_steps"] == 115
    summary = summarise([score, score], cv=[0.8, 0.9])
    assert summary["calibration_cv_accuracy"] == pytest.approx(0.85)
    assert summary["steady_step_accuracy"] == pytest.approx(37 / 39)
    assert summary["missed_share"] == pytest.approx(1 / 3)
    assert summary["false_motion_per_min"] == pytest.approx(2 / 0.4)
    assert summary["latency_median_s"] == pytest.approx(0.45)
    assert summary["stop_latency_p90_s"] == pytest.approx(0.25)
