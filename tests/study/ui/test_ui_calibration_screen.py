"""Calibration prompts and the accept / redo prompt, headless with real events."""

from __future__ import annotations

import numpy as np
import pygame
import pytest

from study.ui import draw
from study.ui.calibration_screen import (
    AcceptPromptState,
    CalibrationDecision,
    CalibrationScreen,
    check_confusion,
    prompt_layout,
)

SIZE = (1024, 768)
LABELS = ["turn_left", "turn_right", "speed_up", "stop", "neutral"]
CONFUSION = np.array([[36, 2, 1, 0, 1], [1, 37, 1, 0, 1], [2, 2, 31, 3, 2], [0, 0, 2, 38, 0], [1, 1, 3, 0, 35]])


def _centre(rect) -> tuple[float, float]:
    return rect.x + rect.w / 2, rect.y + rect.h / 2


def test_accept_state_keys() -> None:
    state = AcceptPromptState(LABELS)
    state.press("r")  # nothing chosen yet
    assert state.decision is None and state.message.startswith("Choose an intent to redo first (keys 1-5")
    state.press("down")
    assert state.selected == 0
    state.press("9")  # not a row
    assert state.selected == 0
    state.press("4")
    state.press("up")
    assert state.selected == 2
    state.press("r")
    assert state.decision == CalibrationDecision("redo", "speed_up")
    state.press("a")  # decided: later keys change nothing
    assert state.decision.action == "redo"


@pytest.mark.parametrize(("key", "action"), [("a", "accept"), ("return", "accept"), ("escape", "abort")])
def test_accept_state_accept_and_abort(key, action) -> None:
    state = AcceptPromptState(LABELS)
    state.press("2")
    state.press(key)
    assert state.decision == CalibrationDecision(action)


def test_check_confusion() -> None:
    assert check_confusion(CONFUSION.tolist(), LABELS).dtype == np.int64
    for bad in (CONFUSION[:4], CONFUSION - 40, CONFUSION + 0.5):
        with pytest.raises(ValueError, match=r"expected 5 x 5 non-negative counts \(rows true, cols predicted\)"):
            check_confusion(bad, LABELS)


@pytest.mark.parametrize(
    ("stage", "text_colour"),
    [("ready", draw.TEXT), ("recording", draw.BAD), ("rest", draw.GOOD)],
)
def test_prompt_stages_draw_big_text(display, events, tmp_path, assert_png_content, stage, text_colour) -> None:
    screen = CalibrationScreen(size=SIZE)
    events.keys(pygame.K_SPACE, pygame.K_a, pygame.K_ESCAPE)
    actions = screen.show_prompt("turn_left", stage=stage, seconds_left=2.4, sample=12, total=40, intent_index=1,
                                 n_intents=5)
    assert actions == ["pause", "abort"]
    assert screen.show_prompt("turn_left", stage=stage, seconds_left=2.3, sample=12, total=40) == []
    pixels = assert_png_content(screen.save_screenshot(tmp_path / f"calib-{stage}.png"), SIZE, min_drawn=0.03)
    headline = np.all(pixels == draw.INTENT_COLOURS["turn_left"], axis=2)
    assert headline[: SIZE[1] // 3].sum() > 5000  # "TURN LEFT", big, in the intent's colour
    lower = pixels[SIZE[1] // 2 : SIZE[1] - 60]
    assert np.all(lower == text_colour, axis=2).sum() > 1500  # countdown / RECORDING / Relax


def test_prompt_rejects_an_unknown_stage(display) -> None:
    with pytest.raises(ValueError, match=r"calibration stage 'go': expected one of \('ready', 'recording', 'rest'\)"):
        CalibrationScreen(size=SIZE).show_prompt("stop", stage="go", seconds_left=1, sample=1, total=40)


def test_ask_accept_by_keys_returns_the_intent_to_redo(display, events, tmp_path, assert_png_content) -> None:
    screen = CalibrationScreen(size=SIZE)
    screen.open()
    events.keys(pygame.K_3, pygame.K_r)
    decision = screen.ask_accept(CONFUSION.trace() / CONFUSION.sum(), CONFUSION, timeout_s=5)
    assert decision == CalibrationDecision("redo", "speed_up")
    pixels = assert_png_content(screen.save_screenshot(tmp_path / "accept.png"), SIZE)
    row = prompt_layout(5, SIZE)["rows"][2][0]
    assert tuple(pixels[row.y + 3, row.x + 3]) == draw.SELECTED  # the chosen row is highlighted


def test_ask_accept_by_mouse(display, events) -> None:
    screen = CalibrationScreen(size=SIZE)
    screen.open()
    page = prompt_layout(5, SIZE)
    events.click(*_centre(page["rows"][4][3]))  # a cell of the "neutral" row
    events.click(*_centre(page["redo"]))
    assert screen.ask_accept(0.9, CONFUSION, timeout_s=5) == CalibrationDecision("redo", "neutral")
    events.click(*_centre(page["accept"]))
    assert screen.ask_accept(0.9, CONFUSION, timeout_s=5) == CalibrationDecision("accept")


def test_ask_accept_window_closed_or_timeout_is_abort(display, events) -> None:
    screen = CalibrationScreen(size=SIZE)
    screen.open()
    events.close_window()
    assert screen.ask_accept(0.9, CONFUSION, timeout_s=5) == CalibrationDecision("abort")
    assert screen.ask_accept(0.9, CONFUSION, timeout_s=0.05) == CalibrationDecision("abort")


def test_ask_accept_rejects_bad_values(display) -> None:
    screen = CalibrationScreen(size=SIZE)
    with pytest.raises(ValueError, match=r"accuracy 91.0: expected a fraction in 0..1"):
        screen.ask_accept(91.0, CONFUSION)
    with pytest.raises(ValueError, match=r"confusion matrix"):
        screen.ask_accept(0.9, CONFUSION[:, :4])


def test_accept_prompt_screenshot_is_legible(display, tmp_path, png_pixels) -> None:
    screen = CalibrationScreen(size=SIZE)
    state = AcceptPromptState(LABELS)
    screen.draw_accept(state, 0.885, CONFUSION)
    pixels = png_pixels(screen.save_screenshot(tmp_path / "accept-plain.png"))
    assert np.all(pixels == draw.ACCENT, axis=2).sum() > 3000  # the big accuracy line and the recall column
    assert np.all(pixels == draw.GOOD, axis=2).sum() > 10000  # the Accept button
