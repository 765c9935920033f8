"""The entry points scripts use (issue 13's list) give a working controller for both shipped decoders."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from interfaces.types import Intent, Velocity

PROTOCOLS = Path(__file__).resolve().parents[2] / "protocols"


@pytest.mark.parametrize("name", ["pilot.toml", "pilot-responsive.toml"])
def test_the_documented_calls_calibrate_and_drive_a_controller(name: str) -> None:
    from interfaces.tactile.controller import TactileController
    from study.calibration import HeadlessCalibrationUI, capture_windows, prompt_timeline, train_and_report
    from study.participant_sim import SimulatedParticipant
    from study.protocol import load_protocol

    protocol = load_protocol(PROTOCOLS / name)
    spec = dataclasses.replace(protocol.calibration, samples_per_intent=8, cv_folds=4)
    slots = prompt_timeline(spec)
    assert len(slots) == 5 * 8 and {s.intent for s in slots} == set(Intent)
    person = SimulatedParticipant(1, seed=7)
    X, y, _ = capture_windows(person.calibration_source(spec), spec, HeadlessCalibrationUI())
    model, report = train_and_report(X, y, spec)
    controller = TactileController(
        protocol.controller_config("tactile"), model, grip_threshold=report["grip_threshold"]
    )
    controller.start()
    steps, velocities = [], []
    for frame in person.calibration_source(spec):
        step = controller.feed(frame)
        velocities.append(controller.poll(frame.t))
        if step is not None:
            steps.append(step)
    assert steps and all(isinstance(s.raw, Intent) and isinstance(s.emitted, Intent) for s in steps)
    assert all(b.t > a.t for a, b in zip(steps, steps[1:], strict=False))
    assert any(s.emitted is not Intent.NEUTRAL for s in steps)  # the calibration's own presses get through
    assert all(isinstance(v, Velocity) for v in velocities) and any(v != Velocity.ZERO for v in velocities)
