"""The decoder bench's scoring, on a hand-made stream with figures computed by hand."""

from __future__ import annotations

import numpy as np
import pytest

from interfaces.types import Intent
from study.bench.decoder import Stream, score_filter, summarise

L, R, S, X, N = Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP, Intent.STOP, Intent.NEUTRAL


def test_latency_misses_and_false_commands_by_hand() -> None:
    schedule = [(0.0, N), (2.0, L), (5.0, X), (7.0, R)]
    t = np.round(np.arange(1, 80) * 0.1, 1)  # steps at 0.1 .. 7.9 s
    emitted = []
    for ti in t:
        if 3.0 <= ti < 4.0 or 5.2 <= ti < 5.4:
            emitted.append(L)  # the turn, and a late turn step after the change to stop (in the window)
        elif 4.5 <= ti < 4.8:
            emitted.append(S)  # never held: a false command
        elif ti >= 6.0:
            emitted.append(X)  # stop, which also runs on through the (never emitted) right turn
        else:
            emitted.append(N)
    stream = Stream(schedule, 8.0, t, [N] * len(t), [N] * len(t), np.zeros((len(t), 5)))
    score = score_filter(stream, emitted, window_s=1.0)
    assert score["latencies"] == pytest.approx([1.0, 1.0, 1.0])  # L at 3.0, X at 6.0, R censored at 8.0 - 7.0
    assert score["hit_latencies"] == pytest.approx([1.0, 1.0])
    assert score["stop_latencies"] == pytest.approx([1.0])
    assert score["missed"] == 1 and score["changes"] == 3
    # speed_up at 4.5 (false); stop after 8.0 - 1.0 = 7.0 is not: 7.0..7.9 has stop in the window
    assert score["false_onsets"] == 1 and score["false_stops"] == 0
    assert score["false_steps"] == 3
    summary = summarise([score])
    assert summary["false_commands_per_min"] == pytest.approx(1 / (8.0 / 60.0))
    assert summary["missed_share"] == pytest.approx(1 / 3)
    assert summary["latency_median_s"] == pytest.approx(1.0)
