"""The fake skin's hands: the script format, keys, following a session's cue file, the live grip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from interfaces.tactile.fake_hand import (
    CueTail,
    GripRenderer,
    HandScript,
    KeyHand,
    PromptHand,
    ScriptedHand,
    format_cue,
)
from interfaces.tactile.skin import participant_grip, total_pressure
from interfaces.types import Intent

L, R, S, X, N = Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP, Intent.STOP, Intent.NEUTRAL

SCRIPT = """\
# a comment line, then steps
0     neutral
1.5   speed_up      # trailing comment
6     release
repeat 8
"""


def test_script_steps_and_repeat() -> None:
    script = HandScript.parse(SCRIPT)
    assert script.steps == ((0.0, N), (1.5, S), (6.0, None)) and script.repeat_s == 8.0
    assert [script.intent_at(t) for t in (0.0, 1.49, 1.5, 5.9, 6.0, 7.9, 8.0, 9.6)] == [N, N, S, S, None, None, N, S]
    once = HandScript.parse("1 turn_left\n3 stop\n")
    assert [once.intent_at(t) for t in (0.5, 1.0, 2.9, 3.0, 100.0)] == [None, L, L, X, X]  # off before the first


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0 neutral\n2 spead_up\n", r"s\.txt:2: 'spead_up' is not an intent \(expected one of turn_left, .*release\)"),
        ("0 neutral\n2 stop\n2 neutral\n", r"s\.txt:3: time 2 s is not after the previous step's 2 s"),
        ("0 neutral stop\n", r"s\.txt:1: expected 'SECONDS INTENT' or 'repeat SECONDS', got '0 neutral stop'"),
        ("-1 neutral\n", r"s\.txt:1: '-1' is not a time in seconds"),
        ("0 neutral\nrepeat 5\n6 stop\n", r"s\.txt:3: nothing may follow the 'repeat' line"),
        ("0 neutral\nrepeat 0\n", r"s\.txt:2: time 0 s is not after the previous step's 0 s"),
        ("# only a comment\n", r"s\.txt: the script has no steps"),
    ],
)
def test_script_errors_name_the_file_and_line(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        HandScript.parse(text, "s.txt")


def test_script_file_that_cannot_be_read(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"cannot read the hand script '.*nope\.txt'"):
        HandScript.load(tmp_path / "nope.txt")


def test_scripted_hand_counts_from_its_start() -> None:
    hand = ScriptedHand(HandScript.parse(SCRIPT), start=100.0)
    assert hand.script_start == 100.0 and hand.intent(101.0) is N and hand.intent(102.0) is S


def test_key_hand_holds_while_repeating_and_returns_to_neutral() -> None:
    hand = KeyHand(release_s=0.7)
    assert hand.intent(0.0) is None  # off the handle until the first key (the tare)
    assert hand.press("w", 1.0) and hand.intent(1.0) is S
    hand.press("w", 1.5)  # auto-repeat keeps it
    assert hand.intent(2.1) is S and hand.intent(2.2) is N  # 0.7 s after the last repeat
    hand.press("A", 3.0)
    assert hand.intent(3.1) is L
    hand.press("x", 3.2)
    assert hand.intent(3.3) is None and hand.intent(10.0) is None  # let go stays off
    assert not hand.press("z", 4.0) and hand.intent(4.0) is None


class Cues:
    """A session's cue file, written as the study writes it."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def write(self, cue: str, **fields: object) -> None:
        with self.path.open("a") as f:
            f.write(format_cue(cue, **fields))


def test_prompt_hand_follows_calibration_then_plays_the_script_in_the_tactile_trial(tmp_path: Path) -> None:
    cues = Cues(tmp_path / "cues.jsonl")
    cues.write("prompt", intent="stop", stage="ready", seconds_left=1.0, sample=1)  # before the fake skin: ignored
    hand = PromptHand(CueTail(cues.path), HandScript.parse("0 neutral\n2 speed_up\n"), np.random.default_rng(0))
    assert hand.intent(0.0) is None  # off the handle: the tare
    cues.write("prompt", intent="turn_left", stage="ready", seconds_left=3.0, sample=1)
    assert hand.intent(10.0) is N  # takes the handle at the countdown
    assert hand.intent(12.9) is N
    assert hand.intent(13.0 + 0.4) is L  # from the recording's start plus a reaction time (<= 0.4 s)
    cues.write("prompt", intent="turn_left", stage="recording", seconds_left=1.0, sample=1)
    assert hand.intent(13.5) is L
    cues.write("prompt", intent="turn_left", stage="rest", seconds_left=1.0, sample=2)
    assert hand.intent(14.0) is L  # the rest cue is read now
    assert hand.intent(14.06) is None  # lets go
    assert hand.intent(14.4) is N  # takes the handle again
    assert hand.intent(15.5) is L
    cues.write("calibration_end")
    assert hand.intent(16.0) is None and hand.script_start is None
    cues.write("trial_start", condition="joystick")
    assert hand.intent(20.0) is None and hand.script_start is None  # the hand is on the joystick
    cues.write("trial_end", condition="joystick")
    cues.write("trial_start", condition="tactile")
    assert hand.intent(30.0) is N and hand.script_start == 30.0
    assert hand.intent(32.0) is S
    cues.write("trial_end", condition="tactile")
    assert hand.intent(40.0) is None and hand.script_start is None


def test_prompt_hand_catches_up_on_a_missed_countdown_cue(tmp_path: Path) -> None:
    cues = Cues(tmp_path / "cues.jsonl")
    hand = PromptHand(CueTail(cues.path), None, np.random.default_rng(1))
    cues.write("prompt", intent="speed_up", stage="recording", seconds_left=1.0, sample=1)
    hand.intent(5.0)
    assert hand.intent(5.41) is S
    cues.write("trial_start", condition="tactile")
    assert hand.intent(6.0) is N  # no script: a neutral hold in the trial


def test_cue_tail_reads_whole_lines_and_survives_truncation(tmp_path: Path) -> None:
    path = tmp_path / "cues.jsonl"
    tail = CueTail(path)
    assert tail.read() == []  # no file yet
    line = format_cue("trial_start", condition="tactile")
    path.write_text(line[:10])
    assert tail.read() == []
    with path.open("a") as f:
        f.write(line[10:] + "not json\n")
    [cue] = tail.read()
    assert cue["cue"] == "trial_start" and cue["condition"] == "tactile" and cue["t_wall"] > 1.6e9
    path.write_text(format_cue("trial_end"))  # a new, shorter file
    assert [c["cue"] for c in tail.read()] == ["trial_end"]


def test_grip_renderer_holds_lets_go_and_regrips() -> None:
    rng = np.random.default_rng(0)
    renderer = GripRenderer(participant_grip(1), rng)
    off = total_pressure(renderer.frame(0.0, None))
    hold = renderer.hold
    held = total_pressure(renderer.frame(1.0, S))
    assert renderer.hold is not hold  # taking the handle is a new hand placement
    ramped = total_pressure(renderer.frame(2.0, S))  # after the rise time
    assert off < 2.0 < 4.0 < ramped and held < ramped
    hold = renderer.hold
    renderer.frame(3.0, L)
    assert renderer.hold is hold  # changing intent keeps the hand where it is
