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


# --- the paper's procedure and its alternatives -------------------------------------------------------------

NASA_TLX = PILOT.with_name("nasa-tlx.toml")


def test_the_pilot_follows_the_papers_procedure() -> None:
    p = load_protocol(PILOT)
    assert p.questionnaire.when == "after_all" and p.calibration.split == "paper"
    assert p.controller_config("joystick").response == "fixed"
    assert p.questionnaire.tlx_items == ("mental", "physical", "temporal", "performance", "frustration")
    assert not p.questionnaire.pairwise_weights
    assert [f.key for f in p.participant_fields] == ["age_band", "gender", "handedness", "mobility_aid"]


def test_nasa_tlx_is_the_pilot_except_its_questionnaire() -> None:
    import tomllib

    pilot, tlx = (tomllib.loads(path.read_text()) for path in (PILOT, NASA_TLX))
    assert set(pilot) == set(tlx)
    for table in pilot:
        if table == "questionnaire":
            continue
        if table == "study":  # its own study name, so its data goes to its own folder
            assert {k: v for k, v in pilot["study"].items() if k != "name"} == {
                k: v for k, v in tlx["study"].items() if k != "name"}
            continue
        assert pilot[table] == tlx[table], table
    q = load_protocol(NASA_TLX).questionnaire
    assert q.scale == (0, 100) and q.step == 5 and q.control == "slider" and q.pairwise_weights
    assert [s.key for s in q.tlx_subscales] == ["mental", "physical", "temporal", "performance", "effort", "frustration"]
    assert all(s.inverted and s.definition for s in q.tlx_subscales)  # higher is worse on every subscale
    assert q.items[3].anchors == ("Perfect", "Failure")
    assert q.check({i.key: 55 for i in q.items})["effort"] == 55
    with pytest.raises(RatingError, match=r"rating mental=52 is out of range: expected an integer 0..100 in steps of 5"):
        q.check({i.key: 52 for i in q.items})


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ('when = "after_all"', 'when = "later"', r"\[questionnaire\]\.when = 'later': expected one of \['after_all', 'after_each'\]"),
        ("step = 1\n", "step = 2\n", r"\[questionnaire\]\.step = 2: expected a step dividing high - low = 9"),
        ('control = "buttons"', 'control = "dial"', r"\[questionnaire\]\.control = 'dial'"),
        ('tlx_items = ["mental"', 'tlx_items = ["effort", "mental"', r"\[questionnaire\]\.tlx_items = \['effort'"),
        ("pairwise_weights = false", "pairwise_weights = 1", r"\[questionnaire\]\.pairwise_weights = 1: expected true or false"),
        ('split = "paper"', 'split = "loo"', r"\[calibration\]\.split = 'loo': expected one of \['paper', 'nested-cv'\]"),
        ('{ key = "handedness"', '{ key = "status"', r"\[participants\.fields\[2\]\]\.key = 'status'"),
        ('levels = ["left", "right", "ambidextrous"]', 'levels = "left"', r"fields\[2\]\]\.levels = 'left'"),
    ],
)
def test_new_keys_are_checked(tmp_path: Path, old: str, new: str, match: str) -> None:
    with pytest.raises(ProtocolError, match=match):
        load_protocol(_edited(tmp_path, old, new))


def test_pairwise_weights_need_two_tlx_items(tmp_path: Path) -> None:
    text = PILOT.read_text().replace("pairwise_weights = false", "pairwise_weights = true")
    text = text.replace('tlx_items = ["mental", "physical", "temporal", "performance", "frustration"]', 'tlx_items = ["mental"]')
    (tmp_path / "p.toml").write_text(text)
    with pytest.raises(ProtocolError, match=r"pairwise_weights = True: expected false unless tlx_items names two"):
        load_protocol(tmp_path / "p.toml")
