"""The dry run's scripted experimenter and simulated participant on the real screens (headless SDL)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from interfaces.tactile.fake_hand import CueTail, PromptHand
from interfaces.types import Intent
from study.dry_run import CueWriter, DryRunEnvironment, ExperimenterScript, ScriptedConsole
from study.live import LiveSnapshot
from study.protocol import load_protocol

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"

SCRIPT = """\
[terminal]
interview = "nothing to add"

[calibration]
keys = ["2", "r"]

[console]
default = [[1.5, "t"], [0.5, "space"]]
tactile = [[3.0, "escape"]]
"""


def test_the_script_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "experimenter.toml"
    path.write_text(SCRIPT)
    script = ExperimenterScript.load(path)
    assert script.calibration_keys == ("2", "r")
    assert script.keys_for("joystick") == ((0.5, "space"), (1.5, "t"))  # in time order
    assert script.keys_for("tactile") == ((3.0, "escape"),)
    assert script.ask("Condition 1 of 3: voice. Brief the participant ... press Enter ") == ""
    assert script.ask("Interview notes (end with an empty line):\n") == "nothing to add"
    assert "[scripted experimenter]" in capsys.readouterr().out  # the terminal still shows what was typed
    assert ExperimenterScript.from_mapping({}) == ExperimenterScript()  # every table optional


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[consle]\ndefault = []\n", r"x\.toml: unknown or malformed table \[consle\]; expected tables"),
        (
            "[terminal]\nanswr = ''\n",
            r"x\.toml: unknown key 'answr' in \[terminal\]; expected \['answer', 'interview'\]",
        ),
        ("[console]\ndefault = [[1.0, 't', 2]]\n", r"\[console\] default: expected \[seconds >= 0, key name\]"),
        ("[console]\ndefault = [[-1.0, 't']]\n", r"\[console\] default: expected \[seconds >= 0, key name\]"),
        ("[console]\ndefault = [[1.0, 'spacebar']]\n", r"'spacebar' is not a pygame key name"),
        ("[calibration]\nkeys = 'a'\n", r"\[calibration\] keys must be a list of key names"),
        ("[terminal]\ninterview = 3\n", r"\[terminal\] interview must be a string"),
        ("[terminal\n", r"experimenter script '.*x\.toml' is not TOML"),
    ],
)
def test_script_errors(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "x.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        ExperimenterScript.load(path)


def test_a_missing_script_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"cannot read the experimenter script '.*nope\.toml'"):
        ExperimenterScript.load(tmp_path / "nope.toml")


def test_console_keys_arrive_through_the_real_console_at_their_trial_times() -> None:
    pytest.importorskip("pygame")
    protocol = load_protocol(PILOT)
    env = DryRunEnvironment(protocol, experimenter=ExperimenterScript(), robot="sim", sensor="sim")
    console = ScriptedConsole(env._console("joystick"), [(0.5, "space"), (1.5, "t"), (1.5, "b")])
    seen: list[tuple[float, str, str | None]] = []
    try:
        for k in range(10):
            elapsed = 0.25 * k
            seen += [(elapsed, e.kind, e.value) for e in console.update(LiveSnapshot(elapsed_s=elapsed, phase="start"))]
    finally:
        console.close()
    # posted after the tick that reached their time, read by the console on the next one
    assert seen == [(0.75, "estop", None), (1.75, "phase", "reached_table"), (1.75, "phase", "picked_bottle")]


def test_calibration_prompts_go_to_the_cue_file_and_the_accept_keys_to_the_screen(tmp_path: Path) -> None:
    pytest.importorskip("pygame")
    cues = tmp_path / "cues.jsonl"
    hand = PromptHand(CueTail(cues), None, np.random.default_rng(0))
    protocol = load_protocol(PILOT)
    script = ExperimenterScript(calibration_keys=("4", "r"))
    env = DryRunEnvironment(protocol, experimenter=script, cues=cues, robot="sim", sensor="sim")
    with env._calibration_screen() as screen:
        screen.show_prompt("stop", stage="ready", seconds_left=3.0, sample=1, total=40)
        assert hand.intent(100.0) is Intent.NEUTRAL  # the fake skin read the countdown: takes the handle
        for stage, left in (("ready", 2.9), ("recording", 1.0), ("rest", 1.0)):
            screen.show_prompt("stop", stage=stage, seconds_left=left, sample=1, total=40)
        decision = screen.ask_accept(0.9, np.eye(5, dtype=int) * 8)
    assert tuple(decision) == ("redo", "stop")  # the keys 4 (the fourth intent) then r on the real accept screen
    lines = [c["stage"] for c in CueTail(cues, from_start=True).read() if c["cue"] == "prompt"]
    assert lines == ["ready", "recording", "rest"]  # one line per stage change
    assert [c["cue"] for c in CueTail(cues, from_start=True).read()][-1] == "calibration_end"


def test_trial_cues_around_each_trial(tmp_path: Path) -> None:
    cues = CueWriter(tmp_path / "cues.jsonl")
    cues("trial_start", condition="tactile")
    cues.prompt("stop", "ready", 2.95, 1)
    cues.prompt("stop", "ready", 2.85, 1)  # same stage and sample: not written again
    read = CueTail(cues.path, from_start=True).read()
    assert [(c["cue"], c.get("condition")) for c in read] == [("trial_start", "tactile"), ("prompt", None)]


def test_the_simulated_participant_answers_on_the_real_questionnaire_window() -> None:
    pytest.importorskip("pygame")
    from study.participant_sim import SimulatedParticipant

    protocol = load_protocol(PILOT)
    env = DryRunEnvironment(protocol, experimenter=ExperimenterScript(), participant=SimulatedParticipant(0, 3),
                            robot="sim", sensor="sim")
    ratings = env.questionnaire("joystick", {"reason": "returned", "duration_s": 120.0, "collisions": 0,
                                             "near_misses": 0, "faults": 0})
    low, high = protocol.questionnaire.scale
    assert list(ratings) == [item.key for item in protocol.questionnaire.items]
    assert all(low <= v <= high for v in ratings.values())  # and equal to the keys pressed (checked inside)


def test_the_documented_dry_run_files_load() -> None:
    from interfaces.tactile.fake_hand import HandScript

    docs = PILOT.parents[1] / "docs" / "dry-run"
    script = ExperimenterScript.load(docs / "experimenter.toml")
    assert script.calibration_keys == ("a",) and [k for _, k in script.keys_for("tactile")] == ["t", "b", "r"]
    hand = HandScript.load(docs / "tactile-hand.txt")
    assert hand.intent_at(2.0) is Intent.SPEED_UP and hand.intent_at(3.05) is None


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--robot", "dds", "--sensor", "/dev/ttyACM0", "--experimenter", "x.toml"],
         r"--experimenter: only for a dry run \(add --dry-run"),
        (["--robot", "dds", "--sensor", "/dev/ttyACM0", "--prompt-cues", "c.jsonl"],
         r"--prompt-cues: only for a dry run"),
        (["--robot", "sim", "--sensor", "sim", "--simulate-participant", "--prompt-cues", "c.jsonl"],
         r"--prompt-cues: for a dry run on the real path"),
        (["--robot", "dds", "--sensor", "/dev/ttyACM0", "--dry-run", "--experimenter", "missing.toml"],
         r"cannot read the experimenter script 'missing\.toml'"),
    ],
)
def test_the_scripted_parts_are_for_dry_runs_only(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                  extra: list[str], message: str) -> None:
    import re

    from study.cli import main

    out = tmp_path / "study"
    code = main(["session", "--protocol", str(PILOT), "--participant", "P01", "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and re.search(message, err), err
    assert not out.exists()  # refused before anything was registered
