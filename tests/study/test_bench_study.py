"""The study bench's summary of trial outcomes, on rows made by hand."""

from __future__ import annotations

import math

import pytest

from study.bench.study_sim import summarise_outcomes


def test_summarise_outcomes_by_hand() -> None:
    def row(condition: str, reason: str, duration: float, collisions: int = 0) -> dict[str, object]:
        return {"condition": condition, "reason": reason, "duration_s": duration, "collisions": collisions}

    rows = [row("joystick", "returned", d) for d in (100.0, 110.0, 120.0)]
    rows += [row("tactile", "returned", 115.0), row("tactile", "returned", 125.0, 1), row("tactile", "timeout", 400.0)]
    rows += [row("voice", "timeout", 400.0, 2)]
    out = summarise_outcomes(rows)
    assert out["joystick"]["completed"] == 3 and out["joystick"]["completion_median_s"] == 110.0
    tactile = out["tactile"]
    assert tactile["trials"] == 3 and tactile["completed"] == 2 and tactile["timeouts"] == 1
    assert tactile["completion_median_s"] == 120.0 and tactile["completion_max_s"] == 125.0  # timeouts left out
    assert tactile["collisions_per_trial"] == pytest.approx(1 / 3)
    assert out["tactile_to_joystick_median"] == pytest.approx(120.0 / 110.0)
    assert out["voice"]["completed"] == 0 and math.isnan(out["voice"]["completion_median_s"])
