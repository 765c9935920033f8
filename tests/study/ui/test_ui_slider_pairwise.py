"""The TLX screens on the headless display: the 0..100 scale line and the pairwise comparisons."""

from __future__ import annotations

import itertools

import numpy as np
import pygame
import pytest

from study.protocol import QuestionnaireItem
from study.ui import draw
from study.ui.pairwise import PairChoice, PairwiseAborted, PairwiseState, PairwiseWindow, pair_layout
from study.ui.questionnaire import QuestionnaireWindow
from study.ui.ratings import layout

SIZE = (1024, 768)
TLX = [
    QuestionnaireItem(
        "mental",
        "Mental Demand",
        "How mentally demanding was the task?",
        True,
        definition="How much mental and perceptual activity was required?",
    ),
    QuestionnaireItem("physical", "Physical Demand", "How physically demanding was the task?", True),
    QuestionnaireItem("temporal", "Temporal Demand", "How hurried or rushed was the pace of the task?", True),
    QuestionnaireItem("performance", "Performance", "How successful were you?", True, anchors=("Perfect", "Failure")),
    QuestionnaireItem("effort", "Effort", "How hard did you have to work?", True),
    QuestionnaireItem(
        "frustration", "Frustration", "How insecure, discouraged, irritated, stressed and annoyed were you?", True
    ),
]


def _strips(window: QuestionnaireWindow) -> list:
    page = layout(window.state, SIZE)
    _, _, first = page["rows"][0]
    return page["targets"][first : first + len(window.state.values)]


def _centre_x(target) -> float:
    return target.rect.x + target.rect.w / 2


def test_the_scale_line_is_drawn_and_tapped_and_dragged(display, events, tmp_path, png_pixels) -> None:
    window = QuestionnaireWindow(TLX, (0, 100), step=5, control="slider", size=SIZE, subtitle="Condition: tactile")
    window.open()
    strips = _strips(window)
    y = strips[0].rect.y + strips[0].rect.h // 2
    path = window.save_screenshot(tmp_path / "unrated.png")
    pixels = png_pixels(path)
    # a scale, not 21 buttons: no button fill anywhere on the line's band
    band = pixels[
        strips[0].rect.y : strips[0].rect.y + strips[0].rect.h, strips[0].rect.x : strips[-1].rect.x + strips[-1].rect.w
    ]
    assert not np.all(band == draw.BUTTON, axis=2).any()
    assert tuple(pixels[y, int(_centre_x(strips[0]) + strips[0].rect.w / 2)]) == draw.MUTED  # the line between ticks
    assert not np.all(pixels == draw.SELECTED, axis=2).any()  # no knob before a rating
    events.click(_centre_x(strips[13]), y)  # tap at the 65 tick
    window.step()
    assert window.state.value_of(0) == 65
    pygame.event.post(
        pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=(int(_centre_x(strips[13])), y), button=1, touch=False)
    )
    for k in (14, 15, 16):  # drag to the right with the button held
        pygame.event.post(pygame.event.Event(pygame.MOUSEMOTION, pos=(int(_centre_x(strips[k])), y), rel=(10, 0),
                                             buttons=(1, 0, 0), touch=False))
    pygame.event.post(pygame.event.Event(pygame.MOUSEMOTION, pos=(int(_centre_x(strips[2])), y), rel=(0, 0),
                                         buttons=(0, 0, 0), touch=False))  # moving without the button: ignored
    window.step()
    assert window.state.value_of(0) == 80
    pixels = png_pixels(window.save_screenshot(tmp_path / "rated.png"))
    assert tuple(pixels[y, int(_centre_x(strips[16]))]) == draw.SELECTED  # the knob sits on the 80 tick


def test_a_dragged_finger_rates_and_touch_synthesised_motion_is_ignored(display, events) -> None:
    window = QuestionnaireWindow(TLX, (0, 100), step=5, control="slider", size=SIZE)
    window.open()
    strips = _strips(window)
    y = strips[0].rect.y + strips[0].rect.h // 2
    events.tap(_centre_x(strips[4]), y, SIZE)
    fields = dict(
        touch_id=1, finger_id=0, x=_centre_x(strips[6]) / SIZE[0], y=y / SIZE[1], dx=0.01, dy=0.0, pressure=1.0
    )
    pygame.event.post(pygame.event.Event(pygame.FINGERMOTION, **fields))
    pygame.event.post(pygame.event.Event(pygame.MOUSEMOTION, pos=(int(_centre_x(strips[18])), y), rel=(1, 0),
                                         buttons=(1, 0, 0), touch=True))
    window.step()
    assert window.state.value_of(0) == 30


def test_the_standard_tlx_with_keys_and_its_screenshot(display, events, tmp_path, assert_png_content) -> None:
    window = QuestionnaireWindow(TLX, (0, 100), step=5, control="slider", size=SIZE, anchors=("Very low", "Very high"))
    window.open()
    for digits in ("55", "20", "100", "0", "35", "75"):
        events.keys(*(getattr(pygame, f"K_{d}") for d in digits), pygame.K_RETURN)
    result = window.step()
    assert result == {"mental": 55, "physical": 20, "temporal": 100, "performance": 0, "effort": 35, "frustration": 75}
    shown = QuestionnaireWindow(TLX, (0, 100), step=5, control="slider", size=SIZE, subtitle="Condition: tactile")
    shown.open()
    shown.state.select(3)
    shown.state.rate(25)
    shown.draw()
    assert_png_content(shown.save_screenshot(tmp_path / "tlx-performance.png"), SIZE)


def test_pairwise_state_shows_every_pair_once_in_a_seeded_order() -> None:
    state = PairwiseState(TLX, seed="P01-tactile")
    assert len(state.pairs) == 15
    assert {frozenset(p) for p in state.pairs} == {
        frozenset(p) for p in itertools.combinations([i.key for i in TLX], 2)
    }
    assert state.pairs == PairwiseState(TLX, seed="P01-tactile").pairs
    assert state.pairs != PairwiseState(TLX, seed="P01-voice").pairs
    state.press("left")
    state.press("2")
    state.press("back")
    assert state.current == 1 and state.choices[1] == state.pairs[1][1]
    state.press("1")  # change the second answer
    assert state.choices[1] == state.pairs[1][0] and state.current == 2
    while not state.done:
        state.press("right")
    result = state.result
    assert [c.position for c in result] == list(range(1, 16))
    assert result[0] == PairChoice(1, *state.pairs[0], state.pairs[0][0])
    assert all(c.chosen in (c.first, c.second) for c in result)


def test_pairwise_window_clicks_and_abort(display, events, tmp_path, assert_png_content) -> None:
    window = PairwiseWindow(TLX, seed=3, size=SIZE, subtitle="Condition: voice")
    window.open()
    assert_png_content(window.save_screenshot(tmp_path / "pair.png"), SIZE)
    left, right = pair_layout(SIZE, can_go_back=False)
    for k in range(15):
        target = left if k % 2 else right
        events.click(target.rect.x + 10, target.rect.y + 10)
    result = window.step()
    assert result is not None and [c.chosen for c in result] == [
        (c.first if k % 2 else c.second) for k, c in enumerate(result)]
    again = PairwiseWindow(TLX, seed=3, size=SIZE)
    again.open()
    events.click(left.rect.x + 10, left.rect.y + 10)
    events.key(pygame.K_ESCAPE)
    with pytest.raises(PairwiseAborted, match=r"closed after 1 of 15 pairs"):
        again.run(timeout_s=5)
