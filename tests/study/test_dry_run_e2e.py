"""A dry run of the real path, end to end, as processes: fake-stretch, fake-skin, tacnav session --dry-run.

What is real: the DDS link to a second process speaking the ROS 2 wire format
(``tacnav fake-stretch``), the serial driver reading the wire format from a
pseudo-terminal (``tacnav fake-skin``), the tare, calibration from those
serial frames, the CK-SVM, the session's threaded tactile feed, the safety
gate, the trial loop, the pygame screens (headless SDL), the joystick
controller reading an SDL virtual joystick, the voice controller's command
handler, and the storage. What stands in: the experimenter (a script of
terminal answers and key presses), the participant (the simulated
participant: its hand is the fake skin following the calibration prompts,
then a script; it moves the virtual joystick, says its voice commands as
text, and types its questionnaire answers), and the robot (fake-stretch).

Shortened for run time (protocol written under tmp_path from
protocols/pilot.toml): 8 calibration samples per intent instead of 40,
countdowns of 0.5 s and rests of 0.4 s instead of 3 s and 1 s, 3
cross-validation folds instead of 5; each trial ends when the scripted
experimenter presses T, B, R after 8 to 16 s.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from study.storage import read_events

ROOT = Path(__file__).resolve().parents[2]
PID = "DRY01"
UNPLUG_AFTER_S = 6.0  # into the tactile trial
UNPLUG_FOR_S = 2.0

EXPERIMENTER = """\
[terminal]
interview = "dry run of the real path"

[calibration]
keys = ["a"]

[console]
default = [[8.0, "t"], [9.0, "b"], [10.0, "r"]]
tactile = [[14.0, "t"], [15.0, "b"], [16.0, "r"]]
"""


def short_protocol(tmp_path: Path) -> Path:
    text = (ROOT / "protocols" / "pilot.toml").read_text()
    for old, new in (
        ("samples_per_intent = 40", "samples_per_intent = 8"),
        ("countdown_s = 3.0", "countdown_s = 0.5"),
        ("rest_between_samples_s = 1.0", "rest_between_samples_s = 0.4"),
        ("cv_folds = 5 ", "cv_folds = 3 "),
    ):
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "dry-run.toml"
    path.write_text(text)
    return path


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f, delimiter="\t" if path.suffix == ".tsv" else ","))


def path_length(trajectory: list[dict[str, str]]) -> float:
    xy = [(float(r["x"]), float(r["y"])) for r in trajectory if r["x"]]
    return sum(math.dist(a, b) for a, b in zip(xy, xy[1:], strict=False))


def test_dry_run_of_the_real_path(tmp_path: Path, fake_stretch: Any, fake_skin: Any, dds_domain: int) -> None:
    protocol = short_protocol(tmp_path)
    # The documented hand: speed up, letting go for 0.15 s every 2 s (shorter than the 0.3 s grip release):
    # each re-grip is a new hand placement, and a CK-SVM of 40 windows misreads some (as neutral, mostly).
    hand = ROOT / "docs" / "dry-run" / "tactile-hand.txt"
    cues = tmp_path / "cues.jsonl"
    experimenter = tmp_path / "experimenter.toml"
    experimenter.write_text(EXPERIMENTER)
    study_dir = tmp_path / "study"
    fake_stretch("--mode", "navigation", timeout=60.0)
    skin = fake_skin("--follow-prompts", str(cues), "--script", str(hand), "--link", str(tmp_path / "skin"),
                     "--participant", "2", "--seed", "2", "--dead-taxels", "3,2",
                     "--unplug-after", str(UNPLUG_AFTER_S), "--unplug-for", str(UNPLUG_FOR_S))
    session = subprocess.run(
        [sys.executable, "-m", "study.cli", "session", "--protocol", str(protocol), "--participant", PID,
         "--robot", "dds", "--domain", str(dds_domain), "--sensor", skin.url, "--dry-run",
         "--simulate-participant", "--experimenter", str(experimenter), "--prompt-cues", str(cues),
         "--out", str(study_dir)],
        capture_output=True, text=True, timeout=800, stdin=subprocess.DEVNULL, env=dict(os.environ),
    )
    assert session.returncode == 0, session.stdout[-3000:] + session.stderr[-3000:]
    code, printed = skin.interrupt()
    assert code == 0, printed
    sub = study_dir / f"sub-{PID}"

    # The session went through calibration and all three conditions, and says it was a dry run.
    model = json.loads((sub / "session.json").read_text())
    assert model["state"] == "done" and sorted(model["completed"]) == ["joystick", "tactile", "voice"]
    assert "dry" in json.dumps(model).lower()
    for condition in model["completed"]:
        ratings = rows(sub / f"cond-{condition}" / f"sub-{PID}_cond-{condition}_ratings.tsv")
        assert len(ratings) == 6 and all(1 <= int(r["value"]) <= 10 for r in ratings)
    assert (sub / f"sub-{PID}_interview.txt").read_text().strip() == "dry run of the real path"
    provenance = model["provenance"][-1] if isinstance(model["provenance"], list) else model["provenance"]
    assert provenance["sensor"] == skin.url and provenance["simulated_components"] == ["participant"]
    assert provenance["sensor_preflight"]["dead_taxels"] == [[3, 2]]  # the preflight read the fake board too
    assert "tactile sensor lost" in (sub / f"sub-{PID}_session.log").read_text()

    # Calibration from serial frames: raw ADC counts in the tare, the board's dead taxel found, 40 windows.
    report = json.loads((sub / "calib" / f"sub-{PID}_calib-report.json").read_text())
    assert report["n_windows"] == 40 and report["dead_taxels"] == [[3, 2]] and report["accuracy"] > 0.5
    assert report["split"] == "paper" and report["n_train"] == 32  # the pilot's 80/20 split of the 40 windows
    with np.load(sub / "calib" / f"sub-{PID}_calib-tare.npz") as tare:
        assert 195.0 <= float(np.median(tare["baseline"])) <= 260.0  # the board's no-touch counts (200 + noise)
    with np.load(sub / "calib" / f"sub-{PID}_calib-windows.npz") as windows:
        assert windows["X"].shape == (40, 45, 11, 5)
        assert np.allclose(np.diff(windows["t_start"])[:7], 1.4, atol=0.05)  # 1 s recording + 0.4 s rest

    # The tactile trial: its bag and log; the robot moved (fake-stretch's odometry); the unplug.
    tactile = sub / "cond-tactile"
    events = read_events(tactile / f"sub-{PID}_cond-tactile_events.jsonl")
    assert events[-1]["kind"] == "trial_end" and events[-1]["reason"] == "returned"
    [unplugged] = [line for line in printed.splitlines() if "unplugged" in line]
    t_unplug = float(re.search(r"\[t_mono ([\d.]+)\]", unplugged).group(1))  # type: ignore[union-attr]
    [lost] = [e for e in events if e["kind"] == "fault" and e["reason"] == "sensor_disconnected"]
    [back] = [e for e in events if e["kind"] == "fault" and e["reason"] == "sensor_reconnected"]
    assert t_unplug <= lost["t_mono"] < back["t_mono"]
    commands = [e for e in events if e["kind"] == "command"]
    assert [c for c in commands if c["t_mono"] < t_unplug][-1]["linear"] > 0.05  # moving when it was pulled
    # Stopped within 0.5 s of the unplug. Until the driver notices the silence the decoder may still emit
    # from frames it already had (a speed-up ramp then logs a command or two): the first zero is what counts.
    zero = next(c for c in commands if c["t_mono"] >= t_unplug and (c["linear"], c["angular"]) == (0.0, 0.0))
    assert zero["t_mono"] - t_unplug <= 0.5 and zero["t_mono"] - lost["t_mono"] <= 0.05  # zero on the fault
    assert all((c["linear"], c["angular"]) == (0.0, 0.0)
               for c in commands if zero["t_mono"] <= c["t_mono"] <= back["t_mono"])
    assert any(e["kind"] == "intent" and e["t_mono"] > back["t_mono"] for e in events)  # decoding again
    trajectory = rows(tactile / f"sub-{PID}_cond-tactile_trajectory.csv")
    assert path_length(trajectory) > 0.1
    assert all(float(r["cmd_linear"]) == 0.0 for r in trajectory if zero["t_mono"] <= float(r["t"]) <= back["t_mono"])
    from study.bag import read_bag

    topics = [m.topic for m in read_bag(tactile / f"sub-{PID}_cond-tactile_bag")]
    assert topics.count("/tacnav/tactile") > 200 and topics.count("/odom") > 100 and "/tacnav/intent" in topics

    # The joystick trial drove the robot through the virtual stick; voice through its words.
    joystick = rows(sub / "cond-joystick" / f"sub-{PID}_cond-joystick_trajectory.csv")
    assert path_length(joystick) > 0.1
    voice = read_events(sub / "cond-voice" / f"sub-{PID}_cond-voice_events.jsonl")
    assert any(e["kind"] == "command" and e["linear"] > 0 for e in voice)

    # The report reads the folder and says on its first screen that it is a dry run.
    from study.cli import main

    assert main(["analyze", str(study_dir), "--no-evaluate", "--out", str(tmp_path / "report")]) == 0
    assert f"DRY RUN: 1 participant(s) (sub-{PID})" in (tmp_path / "report" / "report.html").read_text()
