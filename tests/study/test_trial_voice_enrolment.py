"""The voice enrolment of a trial: bounded retries, then the fixed thresholds, recorded (real recogniser, WAVs)."""

from __future__ import annotations

import contextlib
import csv
import json
import logging
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from interfaces.errors import RecognizerError
from interfaces.events import EventRecorder
from interfaces.voice import (
    FixedThresholdsUsed,
    Thresholds,
    VoiceConfig,
    VoiceEnrolment,
    enrol_with_retries,
    enrolment_from_dict,
)
from study.calibration import load_voice_enrolment
from study.voice_enrolment import load_enrolment_outcome, trial_enrolment

FIXTURES = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "voice"
NOT_COMMANDS = sorted(FIXTURES.glob("oog_*.wav"))


def _microphone(files: list[Path]) -> tuple[Callable[[VoiceConfig], Any], Iterator[Path]]:
    """A microphone stand-in playing ``files`` in order (there is no sound card here), and what is left of them."""
    import speech_recognition as sr

    played = iter(files)

    def capture() -> sr.AudioData:
        with sr.AudioFile(str(next(played))) as source:
            return sr.Recognizer().record(source)

    return (lambda config: contextlib.nullcontext(capture)), played


def _takes(voice: str, repeats: int) -> list[Path]:
    """A voice's enrolment takes in the order the enrolment prompts them (each command ``repeats`` times)."""
    with (FIXTURES / "enrolment" / "manifest.csv").open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["voice"] == voice]
    order = ("turn_left", "turn_right", "speed_up", "stop")
    by_command = {c: [FIXTURES / "enrolment" / r["file"] for r in rows if r["prompted"] == c] for c in order}
    return [take for c in order for take in by_command[c][:repeats]]


def test_every_attempt_failing_falls_back_to_the_fixed_thresholds_and_records_it(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    config = VoiceConfig(enrolment_repeats=1, enrolment_attempts=2, min_confidence_move=-25.0)
    source, left = _microphone(NOT_COMMANDS[:8])  # 2 attempts x 4 takes, none a command
    asked: list[str] = []
    sink = EventRecorder()
    saved = tmp_path / "voice-enrolment.json"
    with caplog.at_level(logging.WARNING, logger="study.voice_enrolment"):
        got = trial_enrolment(config, saved, capture_source=source, ask=lambda q: asked.append(q) or "", sink=sink)
    assert got is None and next(left, None) is None  # the fixed thresholds, after exactly two attempts
    assert sum("Voice enrolment" in q for q in asked) == 8
    assert [q for q in asked if "redo" in q] == ["Press Enter to redo the voice enrolment (attempt 2 of 2) "]
    assert "fixed thresholds" in asked[-1] and str(saved) in asked[-1]  # the experimenter is told
    assert [e[0] for e in sink.events] == ["fault", "fault", "voice_enrolment"]
    assert sink.events[-1][1] == {"thresholds_used": "fixed", "min_confidence_move": -25.0, "confused": [],
                                  "attempts": 2}
    assert any("failed 2 times" in r.getMessage() and r.levelno == logging.WARNING for r in caplog.records)
    record = load_enrolment_outcome(saved)  # the calibration data say which thresholds the trial had
    assert isinstance(record, FixedThresholdsUsed) and record.attempts == 2 and len(record.failures) == 2
    assert record.thresholds == Thresholds(-25.0, config.min_confidence_stop, config.min_margin_move)
    assert "0 moving-command utterances heard as prompted" in record.failures[0]

    asked.clear()  # a resumed session keeps the fixed thresholds, and says so again
    again = EventRecorder()
    assert trial_enrolment(config, saved, capture_source=source, ask=lambda q: asked.append(q) or "",
                           sink=again) is None
    assert [e[0] for e in again.events] == ["voice_enrolment"] and again.events[0][1]["thresholds_used"] == "fixed"
    assert len(asked) == 1 and "fixed thresholds" in asked[0]


def test_an_attempt_that_succeeds_after_a_failure_is_the_enrolment(tmp_path: Path) -> None:
    config = VoiceConfig(enrolment_repeats=2, enrolment_attempts=2)
    source, left = _microphone(NOT_COMMANDS[:8] + _takes("en-029+m4", 2))
    sink = EventRecorder()
    saved = tmp_path / "voice-enrolment.json"
    got = trial_enrolment(config, saved, capture_source=source, ask=lambda q: "", sink=sink)
    assert isinstance(got, VoiceEnrolment) and next(left, None) is None
    assert [e[0] for e in sink.events] == ["fault", "voice_enrolment"]
    assert sink.events[-1][1]["thresholds_used"] == "enrolment"
    assert load_voice_enrolment(saved) == got == load_enrolment_outcome(saved)


def test_no_enrolment_without_the_offline_engine_or_with_zero_repeats(tmp_path: Path) -> None:
    source, _ = _microphone([])
    for config in (VoiceConfig(engine="google"), VoiceConfig(enrolment_repeats=0)):
        sink = EventRecorder()
        assert trial_enrolment(config, tmp_path / "e.json", capture_source=source, ask=lambda q: "", sink=sink) is None
        assert sink.events == [] and not (tmp_path / "e.json").exists()


def test_retries_stop_at_the_bound_and_keep_each_failure() -> None:
    calls: list[int] = []
    failed: list[tuple[int, str]] = []

    def attempt() -> VoiceEnrolment:
        calls.append(1)
        raise RecognizerError(f"attempt {len(calls)} heard nothing")

    got = enrol_with_retries(attempt, attempts=3, fixed=Thresholds(),
                             on_failure=lambda n, e: failed.append((n, str(e))))
    assert got == FixedThresholdsUsed(3, ("attempt 1 heard nothing", "attempt 2 heard nothing",
                                          "attempt 3 heard nothing"), Thresholds())
    assert len(calls) == 3 and [n for n, _ in failed] == [1, 2, 3]
    with pytest.raises(ValueError, match=r"attempts = 0: expected a whole number >= 1"):
        enrol_with_retries(attempt, attempts=0, fixed=Thresholds(), on_failure=lambda n, e: None)


def test_the_fixed_thresholds_record_round_trips_and_is_no_enrolment(tmp_path: Path) -> None:
    record = FixedThresholdsUsed(3, ("a", "b", "c"), Thresholds(-20.0, -45.0, 12.0))
    data = json.loads(json.dumps(record.to_dict()))
    assert data["thresholds_used"] == "fixed" and enrolment_from_dict(data) == record
    with pytest.raises(ValueError, match=r"failed 3 times and the fixed thresholds were used; it holds no enrolment"):
        VoiceEnrolment.from_dict(data)
    with pytest.raises(ValueError, match=r"voice enrolment record: attempts = 0: expected a whole number >= 1"):
        enrolment_from_dict({**data, "attempts": 0})
    with pytest.raises(ValueError, match=r"voice enrolment record: missing field 'fixed'"):
        enrolment_from_dict({k: v for k, v in data.items() if k != "fixed"})
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match=r"bad\.json'"):
        load_enrolment_outcome(bad)


@pytest.mark.parametrize(("value", "ok"), [(1, True), (10, True), (0, False), (11, False), (2.0, False), (True, False)])
def test_enrolment_attempts_in_the_protocol(value: object, ok: bool) -> None:
    if ok:
        assert VoiceConfig.from_mapping({"enrolment_attempts": value}).enrolment_attempts == value
    else:
        with pytest.raises(ValueError, match=r"enrolment_attempts = .*: expected a whole number 1\.\.10"):
            VoiceConfig.from_mapping({"enrolment_attempts": value})
