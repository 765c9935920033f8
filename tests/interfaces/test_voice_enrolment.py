"""Voice enrolment: fitting a speaker's thresholds, persistence, and its effect on real fixtures."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from interfaces.errors import RecognizerError
from interfaces.types import Intent
from interfaces.voice import (
    Recognition,
    VoiceConfig,
    VoiceEnrolment,
    fit_enrolment,
    record_enrolment,
)
from interfaces.voice import enrolment as enrolment_module

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "voice"
ENROLMENT = FIXTURES / "enrolment"
PHRASE = {Intent.TURN_LEFT: "turn left", Intent.TURN_RIGHT: "turn right", Intent.SPEED_UP: "speed up",
          Intent.STOP: "stop"}


def _heard(text: str, confidence: float, margin: float = math.inf) -> Recognition:
    return Recognition(text, None, confidence, margin=margin)


def _takes(confidences: dict[Intent, list[float]]) -> list[tuple[Intent, Recognition]]:
    return [(c, _heard(PHRASE[c], v)) for c, vs in confidences.items() for v in vs]


def test_threshold_is_the_lowest_moving_command_minus_the_slack() -> None:
    takes = _takes({Intent.TURN_LEFT: [-12.0, -15.0], Intent.TURN_RIGHT: [-5.0, 2.0],
                    Intent.SPEED_UP: [-20.0, -9.0], Intent.STOP: [-60.0, -70.0]})
    enrolment = fit_enrolment(takes)
    assert enrolment.min_confidence_move == pytest.approx(-20.0 - enrolment_module.ENROLMENT_SLACK)
    assert enrolment.confused == frozenset()  # stop's low scores do not move the threshold
    assert len(enrolment.samples) == 8


@pytest.mark.parametrize(("lowest", "expected"), [(-70.0, -40.0), (40.0, -10.0)])
def test_threshold_is_kept_between_floor_and_cap(lowest: float, expected: float) -> None:
    takes = _takes({Intent.TURN_LEFT: [lowest, 50.0], Intent.TURN_RIGHT: [50.0, 50.0], Intent.SPEED_UP: [50.0]})
    assert fit_enrolment(takes).min_confidence_move == expected
    assert (enrolment_module.ENROLMENT_FLOOR, enrolment_module.ENROLMENT_CAP) == (-40.0, -10.0)


def test_a_command_heard_for_another_is_confusable() -> None:
    takes = _takes({Intent.TURN_RIGHT: [-5.0, -6.0], Intent.SPEED_UP: [-9.0, -8.0]})
    takes += [(Intent.TURN_LEFT, _heard("turn right", -3.0)), (Intent.TURN_LEFT, _heard("turn left", -30.0))]
    takes += [(Intent.STOP, _heard("speed up", -20.0))]
    enrolment = fit_enrolment(takes)
    assert enrolment.confused == {Intent.TURN_RIGHT, Intent.SPEED_UP}
    # the misheard take does not count towards the threshold; the one heard right does
    assert enrolment.min_confidence_move == pytest.approx(-38.0)


def test_too_few_commands_heard_is_a_clear_error() -> None:
    takes = [(Intent.TURN_LEFT, _heard("", -math.inf)), (Intent.TURN_RIGHT, _heard("stop", -4.0)),
             (Intent.SPEED_UP, _heard("speed up", -10.0))]
    with pytest.raises(RecognizerError, match="voice enrolment: 1 moving-command utterances heard") as err:
        fit_enrolment(takes)
    message = str(err.value)
    assert "1 moving-command utterances heard as prompted, expected at least 3" in message
    assert "turn_left -> 'nothing'" in message and "turn_right -> 'stop'" in message and "\n" not in message


def test_neutral_cannot_be_prompted() -> None:
    with pytest.raises(ValueError, match="prompted command"):
        fit_enrolment([(Intent.NEUTRAL, _heard("stop", 0.0))])


def test_round_trip_through_json_keeps_infinite_margins() -> None:
    enrolment = fit_enrolment(_takes({Intent.TURN_LEFT: [-1.0], Intent.TURN_RIGHT: [-2.0], Intent.SPEED_UP: [-3.0]})
                              + [(Intent.STOP, _heard("turn left", -7.0, 0.5))])
    data = json.loads(json.dumps(enrolment.to_dict()))
    assert VoiceEnrolment.from_dict(data) == enrolment
    assert data["samples"][0]["margin"] == "inf"


@pytest.mark.parametrize(
    ("edit", "message"),
    [({"min_confidence_move": "low"}, "min_confidence_move = 'low': expected a finite number"),
     ({"confused": ["jump"]}, "'jump' is not a valid Intent"),
     ({"samples": None}, "voice enrolment:")],
)
def test_bad_enrolment_file_is_named(edit: dict, message: str) -> None:
    data = {"min_confidence_move": -20.0, "confused": [], "samples": [], **edit}
    with pytest.raises(ValueError, match=message):
        VoiceEnrolment.from_dict(data)
    with pytest.raises(ValueError, match="missing field 'samples'"):
        VoiceEnrolment.from_dict({"min_confidence_move": -20.0, "confused": []})


@pytest.mark.parametrize(("value", "ok"), [(0, True), (3, True), (-1, False), (1.5, False), (True, False)])
def test_enrolment_repeats_in_the_protocol(value: object, ok: bool) -> None:
    if ok:
        assert VoiceConfig.from_mapping({"enrolment_repeats": value}).enrolment_repeats == value
    else:
        with pytest.raises(ValueError, match=r"enrolment_repeats = .*: expected a whole number 0\.\.10"):
            VoiceConfig.from_mapping({"enrolment_repeats": value})


# -- with the real recogniser and the committed fixtures ------------------------------


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def recognizer():
    from interfaces.voice import SphinxCommandRecognizer

    return SphinxCommandRecognizer()


@pytest.fixture(scope="module")
def caribbean(recognizer) -> VoiceEnrolment:
    """The en-029+m4 voice, whose turns the fixed threshold rejects."""
    rows = [r for r in _rows(ENROLMENT / "manifest.csv") if r["voice"] == "en-029+m4"]
    assert len(rows) == 8
    return fit_enrolment((Intent(r["prompted"]), recognizer.recognize_file(ENROLMENT / r["file"])) for r in rows)


def test_enrolment_fixtures_are_listed_for_every_test_voice() -> None:
    rows = _rows(ENROLMENT / "manifest.csv")
    voices = {r["voice"] for r in _rows(FIXTURES / "manifest.csv") if r["expected"]}
    assert {r["voice"] for r in rows} == voices and len(rows) == 8 * len(voices)
    assert all((ENROLMENT / r["file"]).is_file() for r in rows)
    # other speeds than the test commands' (140, 185 words/min)
    assert {r["speed_wpm"] for r in rows} == {"150", "170"}


def test_enrolment_recovers_a_speaker_the_fixed_threshold_rejects(recognizer, caribbean) -> None:
    from interfaces.voice import SphinxCommandRecognizer

    rows = [r for r in _rows(FIXTURES / "manifest.csv") if r["voice"] == "en-029+m4"]
    commands = [r for r in rows if r["expected"]]
    fixed = [recognizer.recognize_file(FIXTURES / r["file"]).command for r in commands]
    enrolled_recognizer = SphinxCommandRecognizer(enrolment=caribbean)
    enrolled = [enrolled_recognizer.recognize_file(FIXTURES / r["file"]).command for r in commands]
    expected = [Intent(r["expected"]) for r in commands]
    assert sum(a == b for a, b in zip(fixed, expected, strict=True)) < len(commands)  # what enrolment is for
    assert enrolled == expected
    assert caribbean.min_confidence_move < recognizer.min_confidence_move
    for r in rows:  # this voice's out-of-grammar phrases still move nothing
        if not r["expected"]:
            assert enrolled_recognizer.recognize_file(FIXTURES / r["file"]).command in (None, Intent.STOP), r["text"]


def test_a_confusable_command_needs_the_larger_margin(caribbean, monkeypatch: pytest.MonkeyPatch) -> None:
    from interfaces.voice import SphinxCommandRecognizer

    path = FIXTURES / "cmd_turn_left_en-029-m4_140.wav"  # heard right, margin 5.4 per frame
    plain = SphinxCommandRecognizer(enrolment=caribbean).recognize_file(path)
    assert plain.command is Intent.TURN_LEFT and 1.0 < plain.margin < 6.0
    confused = VoiceEnrolment(caribbean.min_confidence_move, frozenset({Intent.TURN_LEFT}), caribbean.samples)
    monkeypatch.setattr(enrolment_module, "CONFUSED_MIN_MARGIN", plain.margin + 0.5)
    assert SphinxCommandRecognizer(enrolment=confused).recognize_file(path).command is None
    monkeypatch.setattr(enrolment_module, "CONFUSED_MIN_MARGIN", plain.margin - 0.5)
    assert SphinxCommandRecognizer(enrolment=confused).recognize_file(path).command is Intent.TURN_LEFT


def test_record_enrolment_prompts_each_command_and_recognises_what_is_said(recognizer) -> None:
    import speech_recognition as sr

    rows = {(r["prompted"], r["speed_wpm"]): r["file"] for r in _rows(ENROLMENT / "manifest.csv")
            if r["voice"] == "en-us"}
    prompts: list[tuple[Intent, int, int]] = []

    def capture() -> sr.AudioData:
        command, take, _ = prompts[-1]
        with sr.AudioFile(str(ENROLMENT / rows[(command.value, ("150", "170")[take - 1])])) as source:
            return sr.Recognizer().record(source)

    enrolment = record_enrolment(recognizer, capture, lambda c, k, n: prompts.append((c, k, n)), repeats=2)
    assert [p[0] for p in prompts] == [c for c in PHRASE for _ in range(2)]
    assert [p[1:] for p in prompts[:2]] == [(1, 2), (2, 2)]
    # Each sample is what the recogniser makes of the take captured after its prompt, in order.
    takes = [(c, ENROLMENT / rows[(c.value, speed)]) for c in PHRASE for speed in ("150", "170")]
    direct = [(c, recognizer.recognize_file(f)) for c, f in takes]
    assert [(s.prompted, s.heard, s.confidence) for s in enrolment.samples] == [
        (c, r.text, r.confidence) for c, r in direct
    ]
    assert all(s.heard_as_prompted for s in enrolment.samples)
    # The threshold: the lowest moving-command confidence minus the slack (inside floor and cap here,
    # so the clamp plays no part), by hand from the direct recognitions.
    lowest = min(r.confidence for c, r in direct if c is not Intent.STOP)
    assert enrolment_module.ENROLMENT_FLOOR < lowest - enrolment_module.ENROLMENT_SLACK < enrolment_module.ENROLMENT_CAP
    assert enrolment.min_confidence_move == pytest.approx(lowest - enrolment_module.ENROLMENT_SLACK)
    with pytest.raises(ValueError, match="repeats = 0"):
        record_enrolment(recognizer, capture, lambda *a: None, repeats=0)


def test_cli_enrol_then_recognize(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from study.cli import main

    rows = [r for r in _rows(ENROLMENT / "manifest.csv") if r["voice"] == "en-029+m4"]
    out = tmp_path / "enrolment.json"
    takes = [f"{r['prompted']}={ENROLMENT / r['file']}" for r in rows]
    assert main(["voice", "enrol", "--out", str(out), *takes]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    wav = str(FIXTURES / "cmd_turn_right_en-029-m4_140.wav")
    assert main(["voice", "recognize", wav]) == 0
    assert capsys.readouterr().out == ""
    assert main(["voice", "recognize", wav, "--enrolment", str(out)]) == 0
    assert capsys.readouterr().out == "turn_right\n"
    assert main(["voice", "enrol", "--out", str(out), "left=x.wav"]) == 2
    assert "'left=x.wav': expected COMMAND=FILE.wav" in capsys.readouterr().err
    assert main(["voice", "recognize", wav, "--enrolment", str(tmp_path / "none.json")]) == 2
    assert "none.json' not found" in capsys.readouterr().err
