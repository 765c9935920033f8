from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from interfaces.types import Intent
from study.errors import ProtocolError, RatingError
from study.protocol import load_protocol

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


def _edited(tmp_path: Path, old: str, new: str) -> Path:
    text = PILOT.read_text()
    assert old in text
    out = tmp_path / "p.toml"
    out.write_text(text.replace(old, new, 1))
    return out


def test_pilot_loads_with_its_hash() -> None:
    p = load_protocol(PILOT)
    assert p.sha256 == hashlib.sha256(PILOT.read_bytes()).hexdigest()
    assert p.study.conditions == ("voice", "joystick", "tactile")
    assert p.calibration.intents[0] is Intent.TURN_LEFT
    assert p.calibration.window_samples == 45 and p.calibration.n_windows == 200
    assert p.task.phases[-1] == "returned" and p.task.timeout_s == 300.0
    assert [i.key for i in p.questionnaire.items if i.inverted] == ["mental", "physical", "temporal", "frustration"]
    assert p.section("room")["start"][0] == pytest.approx(6.2)


def test_missing_key_names_file_and_key(tmp_path: Path) -> None:
    bad = _edited(tmp_path, "samples_per_intent = 40\n", "")
    with pytest.raises(ProtocolError, match=r"p\.toml: \[calibration\] is missing key 'samples_per_intent'"):
        load_protocol(bad)


def test_wrong_type_names_value_and_expectation(tmp_path: Path) -> None:
    bad = _edited(tmp_path, "timeout_s = 300.0", 'timeout_s = "long"')
    with pytest.raises(ProtocolError, match=r"\[task\]\.timeout_s = 'long': expected a number > 0"):
        load_protocol(bad)


def test_unknown_condition_section(tmp_path: Path) -> None:
    bad = _edited(tmp_path, 'conditions = ["voice", "joystick", "tactile"]', 'conditions = ["voice", "gaze"]')
    with pytest.raises(ProtocolError, match=r"names 'gaze' but \[conditions\.gaze\] is missing"):
        load_protocol(bad)


def test_bad_intent_list(tmp_path: Path) -> None:
    bad = _edited(tmp_path, '"turn_left", "turn_right"', '"turn_left", "jump"')
    with pytest.raises(ProtocolError, match=r"\[calibration\]\.intents"):
        load_protocol(bad)


def test_not_toml(tmp_path: Path) -> None:
    f = tmp_path / "x.toml"
    f.write_text("[study\n")
    with pytest.raises(ProtocolError, match="not a valid TOML file"):
        load_protocol(f)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ProtocolError, match="cannot be read"):
        load_protocol(tmp_path / "none.toml")


def test_ratings_are_checked() -> None:
    q = load_protocol(PILOT).questionnaire
    good = {item.key: 5 for item in q.items}
    assert q.check(good) == good
    with pytest.raises(RatingError, match=r"rating mental=11 is out of range: expected an integer 1\.\.10"):
        q.check({**good, "mental": 11})
    with pytest.raises(RatingError, match="'frustration' is missing"):
        q.check({k: v for k, v in good.items() if k != "frustration"})
    with pytest.raises(RatingError, match="unknown questionnaire item"):
        q.check({**good, "fun": 3})
