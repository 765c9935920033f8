"""Voice enrolment: fitting a speaker's thresholds, persistence, and its effect on real fixtures."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from interfaces.errors import RecognizerError
from interfaces.types import Intent
from interfaces.voice import (
    Recognition,
    Thresholds,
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


def _heard(text: str, confidence: float, margin: float = math.inf, runner_up: Intent | None = None) -> Recognition:
    return Recognition(text, None, confidence, margin=margin, runner_up=runner_up)


def _takes(confidences: dict[Intent, list[float]]) -> list[tuple[Intent, Recognition, None]]:
    return [(c, _heard(PHRASE[c], v), None) for c, vs in confidences.items() for v in vs]


def test_threshold_is_a_prediction_bound_below_the_takes() -> None:
    # median -25; 1.4826 x MAD = 4.45, pooled with 8 at weight 4 over 9 degrees of freedom: 6.28;
    # t(0.95, 9) = 1.833; sqrt(1 + 1/6) = 1.080: -25 - 1.833 x 6.28 x 1.080 = -37.43
    takes = _takes({Intent.TURN_LEFT: [-20.0, -22.0], Intent.TURN_RIGHT: [-24.0, -26.0],
                    Intent.SPEED_UP: [-28.0, -30.0], Intent.STOP: [-70.0, -80.0]})
    enrolment = fit_enrolment(takes)
    assert enrolment.min_confidence_move == pytest.approx(-37.4338, abs=1e-3)
    assert enrolment.confusable == frozenset()  # stop's low scores do not move the threshold
    assert len(enrolment.samples) == 8


def test_fewer_takes_give_a_wider_slack() -> None:
    assert enrolment_module.prediction_bound([-20.0, -25.0, -30.0]) < enrolment_module.prediction_bound(
        [-20.0, -22.0, -24.0, -26.0, -28.0, -30.0])
    assert enrolment_module.prediction_bound([-20.0, -25.0, -30.0]) == pytest.approx(-42.522, abs=1e-3)


@pytest.mark.parametrize(("takes", "expected"), [
    ([5.0, 8.0, 10.0, 12.0, 15.0, 20.0], -27.5),   # takes far above: the fixed threshold, never stricter
    ([-70.0, -65.0, -60.0], -40.0),                 # far below: the floor
])
def test_threshold_is_never_stricter_than_fixed_and_never_below_the_floor(takes: list[float], expected: float) -> None:
    enrolment = fit_enrolment([(Intent.SPEED_UP, _heard("speed up", v), None) for v in takes])
    assert enrolment.min_confidence_move == expected
    looser = fit_enrolment([(Intent.SPEED_UP, _heard("speed up", v), None) for v in takes], Thresholds(-5.0))
    assert looser.min_confidence_move == (-5.0 if expected == -27.5 else -40.0)


def test_confusions_and_near_misses_make_confusable_pairs() -> None:
    takes = _takes({Intent.TURN_RIGHT: [-5.0, -6.0], Intent.SPEED_UP: [-9.0]})
    takes += [(Intent.TURN_LEFT, _heard("turn right", -3.0), None),  # heard as another command
              (Intent.SPEED_UP, _heard("speed up", -8.0, 4.9, Intent.STOP), None),  # near miss: 4.9 < 5
              (Intent.TURN_LEFT, _heard("turn left", -30.0, 5.0, Intent.SPEED_UP), None)]  # not a near miss
    enrolment = fit_enrolment(takes)
    assert enrolment.confusable == {frozenset({Intent.TURN_LEFT, Intent.TURN_RIGHT}),
                                    frozenset({Intent.SPEED_UP, Intent.STOP})}
    assert enrolment.confused == {Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP}
    assert enrolment.confusable_min_margin == enrolment_module.CONFUSABLE_MIN_MARGIN == 15.0
    # the misheard take does not count towards the threshold; the ones heard right do
    assert [s.confidence for s in enrolment.samples if s.heard_as_prompted] == [-5.0, -6.0, -9.0, -8.0, -30.0]


def test_too_few_commands_heard_is_a_clear_error() -> None:
    takes = [(Intent.TURN_LEFT, _heard("", -math.inf), None), (Intent.TURN_RIGHT, _heard("stop", -4.0), None),
             (Intent.SPEED_UP, _heard("speed up", -10.0), None)]
    with pytest.raises(RecognizerError, match="voice enrolment: 1 moving-command utterances heard") as err:
        fit_enrolment(takes)
    message = str(err.value)
    assert "1 moving-command utterances heard as prompted, expected at least 3" in message
    assert "turn_left -> 'nothing'" in message and "turn_right -> 'stop'" in message and "\n" not in message


def test_neutral_cannot_be_prompted() -> None:
    with pytest.raises(ValueError, match="prompted command"):
        fit_enrolment([(Intent.NEUTRAL, _heard("stop", 0.0), None)])


def _burst(freq: float, seconds: float = 0.6) -> bytes:
    t = np.arange(int(16000 * seconds)) / 16000
    x = np.concatenate([np.zeros(4000), np.sin(2 * np.pi * freq * t) * np.hanning(len(t)) * 8000, np.zeros(4000)])
    return np.round(x).astype("<i2").tobytes()


def test_round_trip_through_json_keeps_templates_and_infinite_margins() -> None:
    takes = [(c, _heard(PHRASE[c], v, runner_up=Intent.STOP), _burst(f)) for c, v, f in (
        (Intent.TURN_LEFT, -1.0, 300.0), (Intent.TURN_LEFT, -2.0, 320.0), (Intent.TURN_RIGHT, -2.0, 900.0),
        (Intent.TURN_RIGHT, -3.0, 950.0), (Intent.SPEED_UP, -3.0, 2000.0))]
    enrolment = fit_enrolment(takes + [(Intent.STOP, _heard("turn left", -7.0, 0.5), None)])
    assert sorted(len(v) for v in enrolment.templates.values()) == [1, 2, 2]
    data = json.loads(json.dumps(enrolment.to_dict()))
    back = VoiceEnrolment.from_dict(data)
    assert data["samples"][0]["margin"] == "inf" and data["format"] == 2
    assert back == enrolment  # the templates too, exactly: they are kept at the file's resolution
    utterance = _burst(900.0, 0.5)
    assert back.match(utterance).nearest is Intent.TURN_RIGHT
    assert back.match(utterance).relative == pytest.approx(enrolment.match(utterance).relative, rel=1e-3)


def test_an_enrolment_file_of_the_first_format_still_reads() -> None:
    """Before templates: the threshold and the commands whose takes were heard for another command."""
    old = {"min_confidence_move": -22.0, "confused": ["turn_right"], "constants": {"slack": 8.0},
           "samples": [{"prompted": "turn_left", "heard": "turn right", "confidence": -3.0, "margin": 2.0}]}
    enrolment = VoiceEnrolment.from_dict(old)
    assert enrolment.templates == {} and enrolment.match(_burst(300.0)) is None
    assert frozenset({Intent.TURN_RIGHT, Intent.TURN_LEFT}) in enrolment.confusable
    assert frozenset({Intent.TURN_RIGHT, Intent.STOP}) in enrolment.confusable
    assert enrolment.confused == {Intent.TURN_RIGHT, Intent.TURN_LEFT, Intent.SPEED_UP}


@pytest.mark.parametrize(
    ("edit", "message"),
    [({"min_confidence_move": "low"}, "min_confidence_move = 'low': expected a finite number"),
     ({"confusable": [["jump", "stop"]]}, "'jump' is not a valid Intent"),
     ({"templates": {"stop": [{"power_db": [1.0, 2.0], "floor_db": [0.0]}]}}, r"template of shape \(2,\)"),
     ({"samples": None}, "voice enrolment:")],
)
def test_bad_enrolment_file_is_named(edit: dict, message: str) -> None:
    data = {"min_confidence_move": -20.0, "confusable": [], "samples": [], **edit}
    with pytest.raises(ValueError, match=message):
        VoiceEnrolment.from_dict(data)
    with pytest.raises(ValueError, match="missing field 'samples'"):
        VoiceEnrolment.from_dict({"min_confidence_move": -20.0, "confusable": []})


@pytest.mark.parametrize(("value", "ok"), [(0, True), (3, True), (-1, False), (1.5, False), (True, False)])
def test_enrolment_repeats_in_the_protocol(value: object, ok: bool) -> None:
    if ok:
        assert VoiceConfig.from_mapping({"enrolment_repeats": value}).enrolment_repeats == value
    else:
        with pytest.raises(ValueError, match=r"enrolment_repeats = .*: expected a whole number 0\.\.10"):
            VoiceConfig.from_mapping({"enrolment_repeats": value})


def test_enrolment_templates_in_the_protocol() -> None:
    assert VoiceConfig().enrolment_templates is True
    assert VoiceConfig.from_mapping({"enrolment_templates": False}).enrolment_templates is False
    with pytest.raises(ValueError, match=r"enrolment_templates = 'no': expected true or false"):
        VoiceConfig.from_mapping({"enrolment_templates": "no"})


# -- with the real recogniser and the committed fixtures ------------------------------


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def recognizer():
    from interfaces.voice import SphinxCommandRecognizer

    return SphinxCommandRecognizer()


def _enrol(recognizer, folder: Path, voice: str, adapt: bool = True) -> VoiceEnrolment:
    from interfaces.voice import enrol_pcm, read_wav_pcm16

    rows = [r for r in _rows(folder / "enrolment" / "manifest.csv") if r["voice"] == voice]
    assert len(rows) == 8
    return enrol_pcm(recognizer, [(Intent(r["prompted"]), read_wav_pcm16(folder / "enrolment" / r["file"]))
                                  for r in rows], adapt=adapt)


@pytest.fixture(scope="module")
def caribbean(recognizer) -> VoiceEnrolment:
    """The en-029+m4 voice, whose turns the fixed threshold rejects."""
    return _enrol(recognizer, FIXTURES, "en-029+m4")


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
    assert sorted(len(t) for t in caribbean.templates.values()) == [2, 2, 2, 2]
    for r in rows:  # this voice's out-of-grammar phrases still move nothing
        if not r["expected"]:
            assert enrolled_recognizer.recognize_file(FIXTURES / r["file"]).command in (None, Intent.STOP), r["text"]


def test_a_confusable_pair_needs_the_margin_the_enrolment_carries(recognizer) -> None:
    from dataclasses import replace

    from interfaces.voice import SphinxCommandRecognizer

    path = FIXTURES / "cmd_turn_left_en-029-m4_185.wav"  # heard right, 10.3 per frame over "stop"
    # the unadapted model's scores and threshold (-40: the floor), no templates
    thresholds_only = replace(_enrol(recognizer, FIXTURES, "en-029+m4", adapt=False), templates={})
    assert thresholds_only.mllr is None and thresholds_only.min_confidence_move == -40.0
    plain = SphinxCommandRecognizer(enrolment=thresholds_only).recognize_file(path)
    assert plain.command is Intent.TURN_LEFT and plain.runner_up is Intent.STOP and 10.0 <= plain.margin < 11.0
    pair = frozenset({frozenset({Intent.TURN_LEFT, Intent.STOP})})
    stricter = replace(thresholds_only, confusable=pair, confusable_min_margin=plain.margin + 0.5)
    assert SphinxCommandRecognizer(enrolment=stricter).recognize_file(path).command is None
    looser = replace(stricter, confusable_min_margin=plain.margin - 0.5)
    assert SphinxCommandRecognizer(enrolment=looser).recognize_file(path).command is Intent.TURN_LEFT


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
    # Each sample is what the model adapted to the takes makes of the take captured after its prompt, in order.
    from interfaces.voice import read_wav_pcm16

    takes = [(c, ENROLMENT / rows[(c.value, speed)]) for c in PHRASE for speed in ("150", "170")]
    assert enrolment.mllr is not None
    direct = [(c, recognizer.measure_pcm(read_wav_pcm16(f), enrolment.mllr)) for c, f in takes]
    assert [(s.prompted, s.heard, s.confidence) for s in enrolment.samples] == [
        (c, r.text, r.confidence) for c, r in direct
    ]
    assert all(s.heard_as_prompted for s in enrolment.samples)
    # The threshold, from the direct recognitions: the prediction bound below the moving commands'
    # confidences, within the floor and never stricter than the fixed threshold.
    moving = [r.confidence for c, r in direct if c is not Intent.STOP]
    bound = enrolment_module.prediction_bound(moving)
    assert enrolment.min_confidence_move == pytest.approx(
        min(recognizer.fixed.min_confidence_move, max(enrolment_module.ENROLMENT_FLOOR, bound)))
    assert set(enrolment.templates) == set(PHRASE) and 0 < enrolment.take_distance < math.inf
    with pytest.raises(ValueError, match="repeats = 0"):
        record_enrolment(recognizer, capture, lambda *a: None, repeats=0)


def test_cli_enrol_then_recognize(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from study.cli import main

    rows = [r for r in _rows(ENROLMENT / "manifest.csv") if r["voice"] == "en-029+m4"]
    out = tmp_path / "enrolment.json"
    takes = [f"{r['prompted']}={ENROLMENT / r['file']}" for r in rows]
    assert main(["voice", "enrol", "--out", str(out), *takes]) == 0
    assert f"8 takes as templates; wrote {out}" in capsys.readouterr().out
    wav = str(FIXTURES / "cmd_turn_right_en-029-m4_140.wav")
    assert main(["voice", "recognize", wav]) == 0
    assert capsys.readouterr().out == ""
    assert main(["voice", "recognize", wav, "--enrolment", str(out), "--explain"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "turn_right\n" and "templates nearest turn_right" in captured.err
    assert main(["voice", "enrol", "--out", str(out), "left=x.wav"]) == 2
    assert "'left=x.wav': expected COMMAND=FILE.wav" in capsys.readouterr().err
    assert main(["voice", "recognize", wav, "--enrolment", str(tmp_path / "none.json")]) == 2
    assert "none.json' not found" in capsys.readouterr().err


# -- the held-out set: measured once by `tacnav bench --only voice` before these tests were written ----


def _with_noise(pcm: bytes, dbfs: float | None, seed: str) -> bytes:
    """The take with seeded white noise at ``dbfs`` RMS added (None: as recorded)."""
    if dbfs is None:
        return pcm
    import zlib

    x = np.frombuffer(pcm, dtype="<i2").astype(np.float64)
    x = x + np.random.default_rng(zlib.crc32(seed.encode())).standard_normal(len(x)) * 32767 * 10 ** (dbfs / 20)
    return np.clip(np.round(x), -32768, 32767).astype("<i2").tobytes()


@pytest.mark.parametrize(("voice", "condition", "noise_dbfs"), [
    ("en-gb-scotland+edward", "noisy", None),
    ("en-us-nyc+john", "noisy", None),
    ("en-gb-x-gbclan+aunty", None, -40.0),  # every take in a noisier room than either condition
])
def test_an_enrolment_of_clean_takes_does_not_reject_noisy_takes_fixed_thresholds_accept(
    recognizer, voice_heldout: Path, voice: str, condition: str | None, noise_dbfs: float | None
) -> None:
    """The rule's guarantee: takes in one quiet sitting are no reason to reject later, noisier commands."""
    from dataclasses import replace

    from interfaces.voice import SphinxCommandRecognizer, read_wav_pcm16

    conditions = {r["condition"] for r in _rows(voice_heldout / "enrolment" / "manifest.csv") if r["voice"] == voice}
    assert conditions == {"clean"}
    enrolment = _enrol(recognizer, voice_heldout, voice)
    takes = [(Intent(r["expected"]), _with_noise(read_wav_pcm16(voice_heldout / r["file"]), noise_dbfs, r["file"]))
             for r in _rows(voice_heldout / "manifest.csv")
             if r["voice"] == voice and r["expected"] and condition in (None, r["condition"])]
    fixed_right = [(c, pcm) for c, pcm in takes if recognizer.recognize_pcm(pcm).command is c]
    assert len(fixed_right) >= len(takes) // 2  # the guarantee is about these
    for with_templates in (True, False):
        enrolled = SphinxCommandRecognizer(enrolment=enrolment if with_templates else replace(enrolment, templates={}))
        assert [enrolled.recognize_pcm(pcm).command for _, pcm in fixed_right] == [c for c, _ in fixed_right]


def test_the_templates_mend_a_turn_the_acoustic_model_hears_the_wrong_way(recognizer, voice_heldout: Path) -> None:
    from interfaces.voice import SphinxCommandRecognizer

    enrolment = _enrol(recognizer, voice_heldout, "en-029+anika", adapt=False)  # the unadapted model's confusion
    assert enrolment.mllr is None
    assert frozenset({Intent.TURN_LEFT, Intent.TURN_RIGHT}) in enrolment.confusable
    for name in ("cmd_turn_left_en-029-anika_135_clean.wav", "cmd_turn_left_en-029-anika_190_noisy.wav"):
        fixed = recognizer.recognize_file(voice_heldout / name)
        assert fixed.text == "turn right" and fixed.command is None
        enrolled = SphinxCommandRecognizer(enrolment=enrolment).recognize_file(voice_heldout / name)
        assert enrolled.command is Intent.TURN_LEFT and enrolled.template.nearest is Intent.TURN_LEFT
