"""Questionnaire rules and the paper-form CSV import, with plain values (no display)."""

from __future__ import annotations

from pathlib import Path

import pytest

from study.errors import ProtocolError, RatingError
from study.protocol import load_protocol
from study.ui.ratings import Action, QuestionnaireState, hit, import_ratings_csv, layout, parse_items

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def items(protocol):
    return protocol["questionnaire"]["items"]


@pytest.fixture
def state(items) -> QuestionnaireState:
    return QuestionnaireState(items, (1, 10))


def test_parse_items_from_toml_data_and_from_protocol_spec(items) -> None:
    parsed, scale = parse_items(items, [1, 10])
    assert [i.key for i in parsed] == ["mental", "physical", "temporal", "performance", "frustration",
                                       "intuitiveness"]
    assert scale == (1, 10)
    assert parsed[0].inverted and not parsed[3].inverted
    spec = load_protocol(ROOT / "protocols" / "pilot.toml", check_controllers=False).questionnaire
    assert parse_items(spec.items, spec.scale) == (parsed, scale)


@pytest.mark.parametrize(
    ("bad_items", "scale", "match"),
    [
        ([{"key": "a", "label": "A", "text": "?"}], [10, 1], r"scale \[10, 1\]: expected two integers"),
        ([{"key": "a", "label": "A", "text": "?"}], [1.5, 10], r"scale \[1.5, 10\]"),
        ([{"key": "a", "label": "A"}], [1, 10], r"item 0 .*expected non-empty strings key, label and text"),
        ([{"key": "a", "label": "A", "text": "?"}] * 2, [1, 10], r"keys \['a', 'a'\]: expected .*unique"),
        ([], [1, 10], r"keys \[\]"),
    ],
)
def test_parse_items_rejects_bad_data(bad_items, scale, match) -> None:
    with pytest.raises(ProtocolError, match=match):
        parse_items(bad_items, scale)


def test_digit_keys_rate_the_current_item_and_zero_is_ten(state) -> None:
    state.press("7")
    assert state.ratings["mental"] == 7
    state.press("0")  # "7" then "0" is 70, not on the scale: "0" alone means 10
    assert state.ratings["mental"] == 10
    state.press("1")
    state.press("0")  # "1" then "0" is 10
    assert state.ratings["mental"] == 10
    state.press("3")
    assert state.ratings["mental"] == 3
    assert state.current == 0 and not state.done


def test_digits_off_a_short_scale_are_refused_with_a_message(items) -> None:
    state = QuestionnaireState(items, (1, 5))
    state.press("8")
    assert state.ratings["mental"] is None
    assert state.message == "8 is not on the scale 1 to 5"
    state.press("0")  # 10 is not on 1..5 either
    assert state.ratings["mental"] is None


def test_arrows_step_and_clamp(state) -> None:
    state.press("right")
    assert state.ratings["mental"] == 1
    state.press("left")
    state.press("left")
    assert state.ratings["mental"] == 1
    state.select(1)
    state.press("left")  # unrated: left starts at the top of the scale
    assert state.ratings["physical"] == 10
    state.press("right")
    assert state.ratings["physical"] == 10


def test_enter_walks_through_and_submits_only_when_complete(state, items) -> None:
    for value in (4, 5, 6, 7, 8):
        state.press(str(value))
        state.press("enter")
    assert state.current == 5 and state.is_last
    state.press("enter")  # last item unanswered: a message, not a result
    assert not state.done
    assert state.message == "Please answer: Intuitiveness"
    state.press("back")
    assert state.current == 4
    state.press("down")
    state.press("9")
    state.press("enter")
    assert state.done
    assert state.result == {"mental": 4, "physical": 5, "temporal": 6, "performance": 7, "frustration": 8,
                            "intuitiveness": 9}
    state.press("1")  # input after submitting changes nothing
    assert state.result["intuitiveness"] == 9


def test_submit_names_all_missing_items_and_jumps_to_the_first(state) -> None:
    state.rate(5, 0)
    state.rate(5, 2)
    assert state.submit() is None
    assert state.message == "Please answer: Physical demand, Performance, Frustration, Intuitiveness"
    assert state.current == 1


def test_clicks_rate_select_and_navigate(state) -> None:
    state.click(Action("rate", 2, 8))
    assert state.ratings["temporal"] == 8 and state.current == 2
    state.click(Action("next"))
    assert state.current == 3
    state.click(Action("back"))
    state.click(Action("back"))
    assert state.current == 1
    state.click(Action("rate", 1, 11))
    assert state.ratings["physical"] is None and "11 is not on the scale" in state.message


@pytest.mark.parametrize("one_at_a_time", [True, False])
def test_layout_targets_fit_the_window_and_do_not_overlap(items, one_at_a_time) -> None:
    state = QuestionnaireState(items, (1, 10), one_at_a_time=one_at_a_time)
    size = (1024, 768)
    targets = layout(state, size)["targets"]
    rates = [t for t in targets if t.action.kind == "rate"]
    assert len(rates) == 10 * (1 if one_at_a_time else len(items))
    for t in targets:
        assert 0 <= t.rect.x and t.rect.x + t.rect.w <= size[0]
        assert 0 <= t.rect.y and t.rect.y + t.rect.h <= size[1]
    for i, a in enumerate(targets):
        for b in targets[i + 1 :]:
            overlap_x = a.rect.x < b.rect.x + b.rect.w and b.rect.x < a.rect.x + a.rect.w
            overlap_y = a.rect.y < b.rect.y + b.rect.h and b.rect.y < a.rect.y + a.rect.h
            assert not (overlap_x and overlap_y), (a, b)
    centre = rates[6].rect
    assert hit(targets, centre.x + centre.w / 2, centre.y + centre.h / 2) == rates[6].action
    assert hit(targets, 1, 1) is None


def _write(tmp_path: Path, text: str, name: str = "form.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


GOOD = "item,value\nmental,7\nphysical,3\ntemporal,5\nperformance,8\nfrustration,2\nintuitiveness,10\n"


def test_import_csv_returns_ratings_in_protocol_order(tmp_path, items) -> None:
    shuffled = "participant_id,condition,item,value\n" + "\n".join(
        f"P01,voice,{line}" for line in reversed(GOOD.splitlines()[1:])
    )
    for text, name in ((GOOD, "a.csv"), (GOOD.replace(",", "\t"), "b.tsv"), (shuffled + "\n\n", "c.csv")):
        ratings = import_ratings_csv(_write(tmp_path, text, name), items, (1, 10))
        assert list(ratings) == [i["key"] for i in items]
        assert ratings == {"mental": 7, "physical": 3, "temporal": 5, "performance": 8, "frustration": 2,
                           "intuitiveness": 10}


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (GOOD.replace("mental,7", "mental,11"),
         r"form.csv' row 2: value 11 for 'mental' is out of range; expected an integer in 1\.\.10"),
        (GOOD.replace("temporal,5", "temporal,0"), r"row 4: value 0 for 'temporal' is out of range"),
        (GOOD.replace("physical,3", "physical,seven"),
         r"row 3: value 'seven' for 'physical' is not an integer in 1\.\.10"),
        (GOOD.replace("physical,3", "physical,3.5"), r"row 3: value '3.5' for 'physical' is not an integer"),
        (GOOD.replace("frustration,2", "frustration,"),
         r"row 6: value for 'frustration' is missing; expected an integer in 1\.\.10"),
        (GOOD.replace("mental,7", "mentl,7"), r"row 2: unknown item 'mentl'; expected one of 'mental', 'physical'"),
        (GOOD + "mental,4\n", r"row 8: item 'mental' appears again \(first in row 2\); expected each item once"),
        (GOOD.replace("intuitiveness,10\n", ""), r"form.csv' has no rating for 'intuitiveness'; expected one row"),
        (GOOD.replace("item,value", "question,answer"),
         r"has columns \['question', 'answer'\]; expected a header with 'item' and 'value'"),
        ("", r"has columns None; expected a header"),
    ],
)
def test_import_csv_errors_name_value_row_and_expectation(tmp_path, items, text, match) -> None:
    with pytest.raises(RatingError, match=match):
        import_ratings_csv(_write(tmp_path, text), items, (1, 10))


def test_import_csv_non_integer_error_is_raised_from_the_parse_error(tmp_path, items) -> None:
    with pytest.raises(RatingError, match=r"row 2: value 'x' for 'mental' is not an integer in 1\.\.10") as info:
        import_ratings_csv(_write(tmp_path, GOOD.replace("mental,7", "mental,x")), items, (1, 10))
    assert isinstance(info.value.__cause__, ValueError)
    assert "\n" not in str(info.value)


def test_import_csv_missing_file_is_an_os_error(tmp_path, items) -> None:
    with pytest.raises(FileNotFoundError, match="nope.csv"):
        import_ratings_csv(tmp_path / "nope.csv", items, (1, 10))


# --- the standard TLX's 0..100 in fives ----------------------------------------------------------------------


@pytest.fixture
def tlx_state(items) -> QuestionnaireState:
    return QuestionnaireState(items, (0, 100), step=5, control="slider")


def test_typed_digits_combine_into_a_rating_on_a_step_five_scale(tlx_state) -> None:
    assert list(tlx_state.values) == list(range(0, 101, 5))
    tlx_state.press("7")  # 7 is not a rating, but 70 and 75 are: wait
    assert tlx_state.ratings["mental"] is None and tlx_state.message == ""
    tlx_state.press("5")
    assert tlx_state.ratings["mental"] == 75
    for digit in "100":
        tlx_state.press(digit)
    assert tlx_state.ratings["mental"] == 100
    tlx_state.press("enter")
    tlx_state.press("0")
    tlx_state.press("5")  # "05" is not typed as 5: a leading zero does not combine
    assert tlx_state.ratings["physical"] == 5
    tlx_state.press("3")  # "53" can never be a rating; "3" can become 30 or 35
    assert tlx_state.ratings["physical"] == 5
    tlx_state.press("0")
    assert tlx_state.ratings["physical"] == 30


def test_arrows_move_one_step_and_values_off_the_steps_are_refused(tlx_state) -> None:
    tlx_state.press("right")
    tlx_state.press("right")
    assert tlx_state.ratings["mental"] == 5
    tlx_state.press("left")
    tlx_state.press("left")
    assert tlx_state.ratings["mental"] == 0
    tlx_state.rate(42)
    assert tlx_state.ratings["mental"] == 0 and "42 is not on the scale 0 to 100 in steps of 5" in tlx_state.message


@pytest.mark.parametrize(("step", "match"), [(3, r"step 3: expected a positive integer dividing high - low = 100"),
                                              (0, r"step 0"), (True, r"step True")])
def test_a_step_that_does_not_divide_the_scale_is_refused(items, step, match) -> None:
    with pytest.raises(ProtocolError, match=match):
        QuestionnaireState(items, (0, 100), step=step)


def test_an_unknown_control_is_refused(items) -> None:
    with pytest.raises(ProtocolError, match=r"control 'dial': expected one of \['buttons', 'slider'\]"):
        QuestionnaireState(items, (1, 10), control="dial")


@pytest.mark.parametrize("one_at_a_time", [True, False])
def test_slider_strips_tile_the_scale_line_without_gaps(items, one_at_a_time) -> None:
    state = QuestionnaireState(items, (0, 100), step=5, control="slider", one_at_a_time=one_at_a_time)
    page = layout(state, (1024, 768))
    for index, _, first in page["rows"]:
        strips = page["targets"][first : first + 21]
        assert [t.action for t in strips] == [Action("rate", index, v) for v in range(0, 101, 5)]
        for a, b in zip(strips, strips[1:], strict=False):
            assert a.rect.x + a.rect.w == b.rect.x and a.rect.y == b.rect.y  # touching, no gap, no overlap
        # a tap anywhere on the line rates the value whose tick is nearest
        line_y = strips[0].rect.y + strips[0].rect.h // 2
        x0 = strips[0].rect.x + strips[0].rect.w / 2
        x1 = strips[-1].rect.x + strips[-1].rect.w / 2
        tick = (x1 - x0) / 20
        assert hit(page["targets"], x0 + 7.4 * tick, line_y) == Action("rate", index, 35)
        assert hit(page["targets"], x0 + 7.6 * tick, line_y) == Action("rate", index, 40)


def test_item_anchors_and_definition_come_through_parse_items() -> None:
    parsed, _ = parse_items([{"key": "performance", "label": "Performance", "text": "How successful?",
                              "anchors": ["Perfect", "Failure"], "definition": "Goals of the task."}], (0, 100), 5)
    assert parsed[0].anchors == ("Perfect", "Failure") and parsed[0].definition == "Goals of the task."
    with pytest.raises(ProtocolError, match=r"item 0 anchors \['Perfect'\]: expected two strings"):
        parse_items([{"key": "p", "label": "P", "text": "?", "anchors": ["Perfect"]}], (0, 100), 5)
