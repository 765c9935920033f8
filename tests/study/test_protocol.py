from __future__ import annotations

import dataclasses
import hashlib
import re
from pathlib import Path

import pytest

from interfaces.compat import tomllib
from interfaces.joystick import JoystickConfig
from interfaces.types import Intent
from study.errors import ProtocolError, RatingError
from study.protocol import inspect_protocol, load_protocol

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


# -- fail closed: unknown keys, types and ranges -------------------------------------------


def _inserted(tmp_path: Path, header: str, line: str) -> Path:
    """The pilot with ``line`` added right after the ``header`` line."""
    text = PILOT.read_text()
    assert f"\n{header}\n" in text, header
    out = tmp_path / "p.toml"
    out.write_text(text.replace(f"\n{header}\n", f"\n{header}\n{line}\n", 1))
    return out


@pytest.mark.parametrize(
    ("header", "line", "table", "suggestion"),
    [
        ("[study]", "control_rate = 20.0", "study", "control_rate_hz"),
        ("[calibration]", "samples_per_intnet = 40", "calibration", "samples_per_intent"),
        ("[safety]", "watchdog_secs = 0.3", "safety", "watchdog_s"),
        ("[task]", "timeout = 300.0", "task", "timeout_s"),
        ("[room]", "start_radus = 0.4", "room", "start_radius"),
        ("[questionnaire]", "instruction = 'x'", "questionnaire", "instructions"),
        ("[robot]", "max_linear_acel = 0.3", "robot", "max_linear_accel"),
        ("[conditions.tactile]", "grip_treshold = 2.0", "conditions.tactile", "grip_threshold"),
        ("[conditions.joystick]", "dead_zon = 0.2", "conditions.joystick", "dead_zone"),
        ("[conditions.voice]", "turn_angle = 15.0", "conditions.voice", "turn_angle_deg"),
    ],
)
def test_every_table_refuses_an_unknown_key_naming_the_nearest(
    tmp_path: Path, header: str, line: str, table: str, suggestion: str
) -> None:
    bad = _inserted(tmp_path, header, line)
    typo = line.split(" =")[0]
    pattern = rf"p\.toml: \[{re.escape(table)}\].*unknown key '{typo}' .*did you mean '{suggestion}'\?"
    with pytest.raises(ProtocolError, match=pattern):
        load_protocol(bad)


def test_unknown_key_in_a_questionnaire_item_and_an_unknown_table(tmp_path: Path) -> None:
    bad = _edited(tmp_path, 'label = "Mental demand",', 'label = "Mental demand", inverse = true,')
    with pytest.raises(
        ProtocolError, match=r"\[questionnaire\.items\[0\]\] has unknown key 'inverse' \(did you mean 'inverted'\?\)"
    ):
        load_protocol(bad)
    bad = _inserted(tmp_path, "[robot]", "[robots]\nx = 1")
    with pytest.raises(ProtocolError, match=r"unknown table \[robots\] \(did you mean 'robot'\?\)"):
        load_protocol(bad)


def test_a_condition_table_not_in_the_study_is_refused(tmp_path: Path) -> None:
    bad = _edited(tmp_path, 'conditions = ["voice", "joystick", "tactile"]', 'conditions = ["voice", "joystick"]')
    with pytest.raises(ProtocolError, match=r"\[conditions\.tactile\] is not in \[study\]\.conditions"):
        load_protocol(bad)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("control_rate_hz = 20.0", "control_rate_hz = 0", r"\[study\]\.control_rate_hz = 0: expected a number >= 1"),
        (
            "samples_per_intent = 40",
            "samples_per_intent = 40.5",
            r"samples_per_intent = 40\.5: expected an integer >= 2",
        ),
        (
            "window_s = 1.0\nsample_rate_hz",
            'window_s = "1"\nsample_rate_hz',
            r"\[calibration\]\.window_s = '1': expected a number",
        ),
        ('returned = "r"', 'returned = " "', r"\[task\]\.phase_keys = .*not SPACE"),
        (
            "inverted = true }",
            'inverted = "yes" }',
            r"\[questionnaire\.items\[0\]\]\.inverted = 'yes': expected true or false",
        ),
        ("[0.2, 0.5, 0.8, 1.9]", "[0.8, 0.5, 0.2, 1.9]", r"\[room\]\.obstacles = .*x_min < x_max"),
        (
            "start = [6.2, 1.0, 3.14159265]",
            "start = [9.2, 1.0, 3.14159265]",
            r"\[room\]\.start = \[9\.2, 1\.0\]: expected a point inside",
        ),
        (
            "odometry_timeout_s = 0.6",
            "odometry_timeout_s = -1",
            r"\[safety\]\.odometry_timeout_s = -1: expected a number > 0",
        ),
        (
            "footprint = [0.34, 0.33] ",
            'footprint = [0.34, "wide"] ',
            r"\[robot\] footprint = \[0\.34, 'wide'\]: expected \[length, width\]",
        ),
        (
            "max_linear = 0.3              # m/s",
            'max_linear = "fast"',
            r"\[robot\] max_linear = 'fast': expected a number",
        ),
    ],
)
def test_types_and_ranges_are_checked(tmp_path: Path, old: str, new: str, message: str) -> None:
    with pytest.raises(ProtocolError, match=message):
        load_protocol(_edited(tmp_path, old, new))


def test_every_safety_key_is_required(tmp_path: Path) -> None:
    bad = _edited(tmp_path, "odometry_startup_s = 2.0 ", "# ")
    with pytest.raises(ProtocolError, match=r"\[safety\] is missing key 'odometry_startup_s'"):
        load_protocol(bad)


@dataclasses.dataclass(frozen=True, slots=True)
class _JoystickWithGain(JoystickConfig):
    """A device config that grew a field (as another issue's change would add one)."""

    gain: float = 1.0


def test_condition_keys_come_from_the_device_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A key is allowed exactly when the controller's config dataclass has a field of that name."""
    from study.controllers import CONTROLLERS

    bad = _inserted(tmp_path, "[conditions.joystick]", "gain = 2.0")
    with pytest.raises(ProtocolError, match=r"\[conditions\.joystick\]: unknown key 'gain'"):
        load_protocol(bad)
    entry = dataclasses.replace(CONTROLLERS["joystick"], config=lambda: _JoystickWithGain)
    monkeypatch.setitem(CONTROLLERS, "joystick", entry)
    assert load_protocol(bad).controller_config("joystick").gain == 2.0
    resolved = {(r.table, r.key): r for r in inspect_protocol(bad).resolved}
    assert resolved["conditions.joystick", "gain"].value == 2.0


# -- fail closed: rules across tables --------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "max_linear = 0.15 ",
            "max_linear = 1.5 ",
            r"\[conditions\.tactile\]\.max_linear = 1\.5: expected at most \[robot\]\.max_linear = 0\.3 m/s",
        ),
        (
            "max_angular = 0.52 ",
            "max_angular = 1.2 ",
            r"\[conditions\.joystick\]\.max_angular = 1\.2: expected at most \[robot\]\.max_angular = 1 rad/s",
        ),
        (
            "max_linear_accel = 0.3        # m/s^2, applied",
            "max_linear_accel = 0.4        # m/s^2, applied",
            r"\[safety\]\.max_linear_accel = 0\.4: expected at most \[robot\]\.max_linear_accel = 0\.3 m/s\^2",
        ),
        (
            "max_linear = 0.3              # m/s",
            "max_linear = 0.5",
            r"\[robot\]\.max_linear = 0\.5: expected at most the Stretch 3's own 0\.3 m/s \(hello-robot/stretch_body",
        ),
        (
            "max_angular_accel = 1.9 ",
            "max_angular_accel = 2.0 ",
            r"\[robot\]\.max_angular_accel = 2\.0: expected at most the Stretch 3's own 1\.9 rad/s\^2",
        ),
        (
            "watchdog_s = 0.3 ",
            "watchdog_s = 0.5 ",
            r"\[safety\]\.watchdog_s = 0\.5: expected less than the driver's command timeout "
            r"\[robot\]\.command_timeout_s = 0\.5 s",
        ),
        (
            "control_rate_hz = 20.0",
            "control_rate_hz = 2.0",
            r"\[safety\]\.watchdog_s = 0\.3: expected more than the republish period "
            r"1 / \[study\]\.control_rate_hz = 0\.5 s",
        ),
        (
            "odometry_timeout_s = 0.6",
            "odometry_timeout_s = 0.03",
            r"\[safety\]\.odometry_timeout_s = 0\.03: expected more than one odometry period",
        ),
    ],
)
def test_rules_across_tables(tmp_path: Path, old: str, new: str, message: str) -> None:
    with pytest.raises(ProtocolError, match=message):
        load_protocol(_edited(tmp_path, old, new))


def test_the_wheel_speed_rule_fires_only_above_the_limit(tmp_path: Path) -> None:
    # 0.14 m/s + 1.0 rad/s * 0.3153 m / 2 = 0.298 m/s: within the Stretch 3's 0.3 m/s per wheel
    near = _edited(tmp_path, "max_angular = 0.5  ", "max_angular = 1.0  ")
    assert load_protocol(near).controller_config("voice").max_angular == 1.0
    # 0.15 + 0.158 = 0.308 m/s: the driver would clip the outer wheel
    near.write_text(near.read_text().replace("max_linear = 0.14 ", "max_linear = 0.15 ", 1))
    with pytest.raises(ProtocolError, match=r"\[conditions\.voice\] max_linear \+ max_angular .* = 0\.308 m/s"):
        load_protocol(near)


def test_every_problem_is_collected(tmp_path: Path) -> None:
    bad = _edited(tmp_path, "watchdog_s = 0.3 ", "watchdog_secs = 0.3 ")
    bad.write_text(bad.read_text().replace("max_linear = 0.15 ", "max_linear = 1.5 ", 1))
    with pytest.raises(ProtocolError, match="unknown key 'watchdog_secs'") as info:
        load_protocol(bad)
    problems = info.value.problems
    assert any("unknown key 'watchdog_secs' (did you mean 'watchdog_s'?)" in p for p in problems), problems
    assert any("[conditions.tactile].max_linear = 1.5" in p for p in problems), problems
    assert f"more: run tacnav protocol check {bad}" in str(info.value)
    report = inspect_protocol(bad)
    assert report.protocol is None and report.problems == list(problems)


# -- the responsive tactile decoder ----------------------------------------------------------

RESPONSIVE = PILOT.with_name("pilot-responsive.toml")


def test_pilot_responsive_differs_from_pilot_only_in_the_tactile_decoder() -> None:
    pilot, ours = tomllib.loads(PILOT.read_text()), tomllib.loads(RESPONSIVE.read_text())
    tactile, our_tactile = pilot["conditions"].pop("tactile"), ours["conditions"].pop("tactile")
    assert pilot == ours
    changed = {k for k in set(tactile) | set(our_tactile) if tactile.get(k) != our_tactile.get(k)}
    assert changed == {"model", "output_filter", "filter_params"}
    assert set(our_tactile["filter_params"]) - set(tactile["filter_params"]) == {"evidence"}
    assert RESPONSIVE.read_text().startswith("# Tac-Nav pilot study with our responsive tactile decoder")


def test_the_calibration_trains_what_the_tactile_decoder_reads() -> None:
    assert load_protocol(PILOT).calibration.tactile_model == "paper"
    p = load_protocol(RESPONSIVE)
    assert p.calibration.tactile_model == "responsive"
    config = p.controller_config("tactile")
    assert (config.model, config.output_filter) == ("responsive", "evidence")
    assert config.make_filter().enter[Intent.STOP] == 0.4


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            'output_filter = "evidence"',
            'output_filter = "unanimous"',
            r"model = 'responsive' with output_filter = 'unanimous': "
            r"expected model = 'responsive' with output_filter = 'evidence'",
        ),
        ('model = "responsive"', 'model = "fast"', r"model = 'fast': expected one of \['paper', 'responsive'\]"),
        (
            'method = "ck-svm"',
            'method = "rbf-svm"',
            r"\[calibration\]\.method = 'rbf-svm': expected 'ck-svm' \(\[conditions\.tactile\]\.model = 'responsive'",
        ),
        (
            "window_samples = 45 ",
            "window_samples = 40 ",
            r"\[conditions\.tactile\]\.window_samples = 40: expected window_s \* \[calibration\]\.sample_rate_hz = 45",
        ),
        ("exit = 0.8 ", "exit = 0.99 ", r"filter_params\.evidence: output filter parameter exit=0\.99"),
    ],
)
def test_responsive_settings_are_checked(tmp_path: Path, old: str, new: str, message: str) -> None:
    text = RESPONSIVE.read_text()
    assert old in text
    bad = tmp_path / "r.toml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(ProtocolError, match=message):
        load_protocol(bad)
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
    from interfaces.compat import tomllib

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
    assert [s.key for s in q.tlx_subscales] == [
        "mental",
        "physical",
        "temporal",
        "performance",
        "effort",
        "frustration",
    ]
    assert all(s.inverted and s.definition for s in q.tlx_subscales)  # higher is worse on every subscale
    assert q.items[3].anchors == ("Perfect", "Failure")
    assert q.check({i.key: 55 for i in q.items})["effort"] == 55
    with pytest.raises(
        RatingError, match=r"rating mental=52 is out of range: expected an integer 0..100 in steps of 5"
    ):
        q.check({i.key: 52 for i in q.items})


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (
            'when = "after_all"',
            'when = "later"',
            r"\[questionnaire\]\.when = 'later': expected one of \['after_all', 'after_each'\]",
        ),
        ("step = 1\n", "step = 2\n", r"\[questionnaire\]\.step = 2: expected a step dividing high - low = 9"),
        ('control = "buttons"', 'control = "dial"', r"\[questionnaire\]\.control = 'dial'"),
        ('tlx_items = ["mental"', 'tlx_items = ["effort", "mental"', r"\[questionnaire\]\.tlx_items = \['effort'"),
        (
            "pairwise_weights = false",
            "pairwise_weights = 1",
            r"\[questionnaire\]\.pairwise_weights = 1: expected true or false",
        ),
        (
            'split = "paper"',
            'split = "loo"',
            r"\[calibration\]\.split = 'loo': expected one of \['paper', 'nested-cv'\]",
        ),
        ('{ key = "handedness"', '{ key = "status"', r"\[participants\.fields\[2\]\]\.key = 'status'"),
        ('levels = ["left", "right", "ambidextrous"]', 'levels = "left"', r"fields\[2\]\]\.levels = 'left'"),
    ],
)
def test_new_keys_are_checked(tmp_path: Path, old: str, new: str, match: str) -> None:
    with pytest.raises(ProtocolError, match=match):
        load_protocol(_edited(tmp_path, old, new))


def test_pairwise_weights_need_two_tlx_items(tmp_path: Path) -> None:
    text = PILOT.read_text().replace("pairwise_weights = false", "pairwise_weights = true")
    text = text.replace(
        'tlx_items = ["mental", "physical", "temporal", "performance", "frustration"]', 'tlx_items = ["mental"]'
    )
    (tmp_path / "p.toml").write_text(text)
    with pytest.raises(ProtocolError, match=r"pairwise_weights = True: expected false unless tlx_items names two"):
        load_protocol(tmp_path / "p.toml")
