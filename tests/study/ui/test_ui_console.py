"""The experimenter console on the headless display, driven by real key events."""

from __future__ import annotations

import numpy as np
import pygame
import pytest

from interfaces.types import Velocity
from study.live import LiveSnapshot
from study.ui import draw
from study.ui.console import Console, ConsoleEvent
from study.ui.doc_images import example_snapshot
from study.ui.questionnaire import QuestionnaireWindow

SIZE = (1280, 800)


_snapshot = example_snapshot  # the docs' scene: a tactile trial 83 s in, on the pilot route


@pytest.fixture
def console(display, protocol) -> Console:
    return Console(protocol["room"], footprint=protocol["robot"]["footprint"],
                   phase_keys=protocol["task"]["phase_keys"], phases=protocol["task"]["phases"],
                   max_linear=0.15, max_angular=0.15, size=SIZE).open()


def test_keys_become_events_in_order_and_reach_the_callback(display, protocol, events) -> None:
    seen: list[ConsoleEvent] = []
    console = Console(protocol["room"], phase_keys=protocol["task"]["phase_keys"], on_event=seen.append, size=SIZE)
    keys = protocol["task"]["phase_keys"]
    bottle = keys["picked_bottle"]
    assert (keys["reached_table"], keys["returned"]) == ("t", "r")
    events.keys(pygame.K_t, pygame.K_x, pygame.K_SPACE, pygame.key.key_code(bottle), pygame.K_r, pygame.K_ESCAPE)
    got = console.update(_snapshot())
    assert got == [
        ConsoleEvent("phase", "reached_table", "t"),
        ConsoleEvent("estop", None, "space"),
        ConsoleEvent("phase", "picked_bottle", bottle),
        ConsoleEvent("phase", "returned", "r"),
        ConsoleEvent("abort", None, "escape"),
    ]
    assert seen == got
    assert console.update(_snapshot()) == []  # only the events since the last call


def test_closing_the_window_stops_then_aborts(console, events) -> None:
    events.close_window()
    assert console.update(_snapshot()) == [ConsoleEvent("estop", None, "window"), ConsoleEvent("abort", None, "window")]


def test_phase_keys_may_not_take_space_or_escape(display, protocol) -> None:
    with pytest.raises(ValueError, match=r"phase key 'space' for 'returned' is taken \(estop\)"):
        Console(protocol["room"], phase_keys={"returned": "space"})


def test_screenshot_shows_skin_intents_velocity_and_trail(
    console, events, tmp_path, assert_png_content, png_pixels
) -> None:
    events.key(pygame.K_t)
    assert console.update(_snapshot(elapsed_s=61.2)) == [ConsoleEvent("phase", "reached_table", "t")]
    console.update(_snapshot(phase="reached_table"))  # the session has applied the phase by the next tick
    path = console.save_screenshot(tmp_path / "console.png")
    pixels = assert_png_content(path, SIZE)
    hot = tuple(int(v) for v in console._lut[255])

    def count(colour) -> int:
        return int(np.all(pixels == colour, axis=2).sum())

    assert count(hot) > 1000  # the 1.0 taxel, a whole cell at the top of the colour scale
    assert count(draw.INTENT_COLOURS["turn_left"]) > 2000  # raw intent box and two buffer cells
    assert count(draw.INTENT_COLOURS["speed_up"]) > 4000  # emitted intent box and four buffer cells
    assert count(draw.ACCENT) > 300  # trail, commanded bars, phase text

    console.update(_snapshot(taxels=np.zeros((11, 5)), raw_intent=None, emitted_intent=None, buffer=()))
    quiet = png_pixels(console.save_screenshot(tmp_path / "quiet.png"))
    assert int(np.all(quiet == hot, axis=2).sum()) < 100  # only the colour bar's top
    assert int(np.all(quiet == draw.INTENT_COLOURS["speed_up"], axis=2).sum()) == 0


def test_estop_banner(console, tmp_path, assert_png_content) -> None:
    console.update(_snapshot(estop=True, commanded=Velocity.ZERO))
    pixels = assert_png_content(console.save_screenshot(tmp_path / "estop.png"), SIZE)
    banner = np.all(pixels[:50] == draw.BAD, axis=2).mean()
    assert banner > 0.8


def test_a_joystick_trial_before_the_first_odometry_draws(console, tmp_path, assert_png_content) -> None:
    snapshot = LiveSnapshot(elapsed_s=0.0, phase="start", condition="joystick", participant_id="P02")
    assert console.update(snapshot) == []
    assert_png_content(console.save_screenshot(tmp_path / "empty.png"), SIZE)


def test_console_takes_the_window_back_after_the_questionnaire(console, protocol, tmp_path) -> None:
    console.update(_snapshot())
    spec = protocol["questionnaire"]
    QuestionnaireWindow(spec["items"], spec["scale"], size=(1024, 768)).open()
    assert pygame.display.get_surface().get_size() == (1024, 768)
    console.update(_snapshot())
    assert pygame.display.get_surface().get_size() == SIZE
