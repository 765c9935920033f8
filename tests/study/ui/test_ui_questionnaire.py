"""The questionnaire window driven by real pygame events on the headless display."""

from __future__ import annotations

import numpy as np
import pygame
import pytest

from study.ui.questionnaire import QuestionnaireAborted, QuestionnaireWindow, run_questionnaire
from study.ui.ratings import layout

SIZE = (1024, 768)


@pytest.fixture
def spec(protocol):
    return protocol["questionnaire"]


def _centre(target) -> tuple[float, float]:
    r = target.rect
    return r.x + r.w / 2, r.y + r.h / 2


def test_keys_answer_every_item_one_at_a_time(display, events, spec, tmp_path, assert_png_content) -> None:
    window = QuestionnaireWindow(spec["items"], spec["scale"], instructions=spec["instructions"],
                                 subtitle="Condition: joystick (2 of 3)", size=SIZE)
    window.open()
    events.keys(pygame.K_7, pygame.K_RETURN, pygame.K_3, pygame.K_RETURN)
    assert window.step() is None
    assert window.state.current == 2
    window.save_screenshot(tmp_path / "q-third.png")
    pixels = assert_png_content(tmp_path / "q-third.png", SIZE)
    events.keys(pygame.K_LEFT, pygame.K_BACKSPACE, pygame.K_BACKSPACE)  # temporal = 10, back to mental
    window.step()
    assert window.state.current == 0
    events.keys(pygame.K_8)  # change mental to 8
    events.key(pygame.K_TAB)
    events.keys(pygame.K_TAB, pygame.K_TAB, pygame.K_KP_6, pygame.K_RETURN, pygame.K_1, pygame.K_0, pygame.K_RETURN)
    events.keys(pygame.K_2, pygame.K_RETURN)
    result = window.step()
    assert result == {"mental": 8, "physical": 3, "temporal": 10, "performance": 6, "frustration": 10,
                      "intuitiveness": 2}
    window.save_screenshot(tmp_path / "q-done.png")
    done = assert_png_content(tmp_path / "q-done.png", SIZE, min_colours=5, min_drawn=0.005)  # "Thank you!"
    assert not np.array_equal(pixels, done)


def test_mouse_clicks_and_touch_answer_all_items_on_one_page(display, events, spec) -> None:
    window = QuestionnaireWindow(spec["items"], spec["scale"], one_at_a_time=False,
                                 instructions=spec["instructions"], size=SIZE)
    window.open()
    targets = layout(window.state, SIZE)["targets"]
    wanted = {"mental": 2, "physical": 9, "temporal": 4, "performance": 7, "frustration": 1, "intuitiveness": 10}
    for index, item in enumerate(spec["items"]):
        (target,) = [t for t in targets if t.action == ("rate", index, wanted[item["key"]])]
        if index % 2:
            events.tap(*_centre(target), SIZE)  # FINGERDOWN plus SDL's synthesised mouse click: counted once
        else:
            events.click(*_centre(target))
    events.click(*_centre(targets[-1]))  # "Done": in the same batch, after every item is answered
    result = window.step()
    assert result == wanted


def test_submitting_with_gaps_shows_a_message_and_jumps(display, events, spec, tmp_path, png_pixels) -> None:
    window = QuestionnaireWindow(spec["items"], spec["scale"], size=SIZE)
    window.open()
    targets = layout(window.state, SIZE)["targets"]
    events.click(*_centre([t for t in targets if t.action.value == 5][0]))  # mental = 5
    for _ in range(5):
        events.key(pygame.K_DOWN)
    events.key(pygame.K_RETURN)  # "Done" on the last item with four unanswered
    assert window.step() is None
    assert (
        window.state.message
        == "Please answer: Physical demand, Temporal demand, Performance, Frustration, Intuitiveness"
    )
    assert window.state.current == 1
    path = window.save_screenshot(tmp_path / "q-message.png")
    red = np.all(png_pixels(path) == (220, 50, 47), axis=2)  # the message is drawn in draw.BAD
    assert red.sum() > 200


def test_single_item_page_marks_the_chosen_value(display, events, spec, tmp_path, assert_png_content) -> None:
    window = QuestionnaireWindow(spec["items"], spec["scale"], instructions=spec["instructions"],
                                 subtitle="Condition: tactile (1 of 3)", size=SIZE)
    window.open()
    events.keys(pygame.K_6, pygame.K_RETURN, pygame.K_4)
    window.step()
    path = window.save_screenshot(tmp_path / "q-single.png")
    pixels = assert_png_content(path, SIZE)
    targets = layout(window.state, SIZE)["targets"]
    four = [t for t in targets if t.action.value == 4][0].rect
    five = [t for t in targets if t.action.value == 5][0].rect
    assert tuple(pixels[four.y + 5, four.x + four.w // 2]) == (30, 120, 220)  # chosen value: draw.SELECTED
    assert tuple(pixels[five.y + 5, five.x + five.w // 2]) == (58, 64, 80)  # others: draw.BUTTON


def test_run_returns_the_ratings(display, events, spec) -> None:
    for digit in (pygame.K_1, pygame.K_2, pygame.K_3, pygame.K_4, pygame.K_5, pygame.K_6):
        events.keys(digit, pygame.K_RETURN)
    assert run_questionnaire(spec["items"], spec["scale"], size=SIZE, timeout_s=10) == {
        "mental": 1, "physical": 2, "temporal": 3, "performance": 4, "frustration": 5, "intuitiveness": 6}


@pytest.mark.parametrize("how", ["escape", "close", "timeout"])
def test_run_raises_when_aborted(display, events, spec, how) -> None:
    events.keys(pygame.K_4)
    if how == "escape":
        events.key(pygame.K_ESCAPE)
    elif how == "close":
        events.close_window()
    with pytest.raises(QuestionnaireAborted, match=r"closed before it was submitted \(answered: \['mental'\]\)"):
        run_questionnaire(spec["items"], spec["scale"], size=SIZE, timeout_s=0.2)


def test_fullscreen_window_uses_the_desktop_size(display, spec, tmp_path, assert_png_content) -> None:
    window = QuestionnaireWindow(spec["items"], spec["scale"], fullscreen=True)
    window.open()
    size = pygame.display.get_surface().get_size()
    assert pygame.display.get_surface().get_flags() & pygame.FULLSCREEN
    assert_png_content(window.save_screenshot(tmp_path / "full.png"), size)


def test_one_tap_counts_once(display, events, spec) -> None:
    window = QuestionnaireWindow(spec["items"], spec["scale"], size=SIZE)
    window.open()
    targets = layout(window.state, SIZE)["targets"]
    events.tap(*_centre([t for t in targets if t.action.value == 3][0]), SIZE)
    events.tap(*_centre([t for t in targets if t.action.kind == "next"][0]), SIZE)
    window.step()
    assert window.state.ratings["mental"] == 3
    assert window.state.current == 1  # not 2: the synthesised mouse click of the tap is ignored


def test_window_works_after_someone_else_called_pygame_quit(display, spec, tmp_path, assert_png_content) -> None:
    QuestionnaireWindow(spec["items"], spec["scale"], size=SIZE).open()  # fonts cached
    pygame.quit()  # as another part of the program (e.g. the joystick controller) might
    window = QuestionnaireWindow(spec["items"], spec["scale"], size=SIZE)
    window.open()
    assert_png_content(window.save_screenshot(tmp_path / "again.png"), SIZE)
