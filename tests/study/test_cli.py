"""Exit codes a script can tell apart: 0 ok, 1 unexpected, 2 usage, 3 protocol/configuration,
4 device unavailable, 5 data refusal; every error is one line on stderr."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

import study.commands.analyze
from interfaces.errors import (
    ConfigurationError,
    JoystickError,
    OptionalDependencyError,
    RecognizerError,
    RobotLinkError,
    SensorDisconnectedError,
    SensorTimeoutError,
)
from study.cli import exit_code, main
from study.errors import (
    DataRefusalError,
    ParticipantError,
    ParticipantExistsError,
    ProtocolError,
    StorageError,
    UsageError,
)

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


@pytest.mark.parametrize(
    ("error", "code"),
    [
        (UsageError("--participants 0"), 2),
        (ParticipantError("participant ID '../x'"), 2),
        (FileNotFoundError("audio file 'x.wav' not found"), 2),
        (ProtocolError("p.toml: [safety] has unknown key"), 3),
        (ConfigurationError("ROS_DOMAIN_ID='x'"), 3),
        (OptionalDependencyError("the dds link needs the cyclonedds package"), 3),
        (RobotLinkError("no odometry within 2.0 s"), 4),
        (SensorDisconnectedError("cannot open tactile sensor port"), 4),
        (SensorTimeoutError("no valid tactile frame"), 4),
        (JoystickError("no joystick"), 4),
        (RecognizerError("no microphone"), 4),
        (DataRefusalError("would overwrite"), 5),
        (ParticipantExistsError("participant 'P01' already exists"), 5),
        (StorageError("disk full"), 1),
        (KeyError("a bug"), 1),
        (RuntimeError("a bug"), 1),
    ],
)
def test_each_error_type_has_its_exit_code(error: BaseException, code: int) -> None:
    assert exit_code(error) == code


def _err(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def test_usage_protocol_and_refusal_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--participants", "0", "--out", str(tmp_path / "d")]) == 2
    assert "--participants 0" in _err(capsys)
    bad = tmp_path / "bad.toml"
    bad.write_text(PILOT.read_text().replace("watchdog_s = 0.3 ", "watchdog_secs = 0.3 "))
    assert main(["session", "--protocol", str(bad), "--participant", "P01", "--robot", "sim",
                 "--simulate-participant", "--out", str(tmp_path / "s")]) == 3
    assert "did you mean 'watchdog_s'?" in _err(capsys)
    real = tmp_path / "real"
    real.mkdir()
    (real / "dataset_description.json").write_text(json.dumps({"simulated": False}))
    assert main(["demo", "--force", "--out", str(real)]) == 5
    assert "refusing to replace it even with --force" in _err(capsys)
    assert (real / "dataset_description.json").exists()


def test_an_unexpected_error_is_one_line_and_exit_1(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    def broken(args: argparse.Namespace) -> int:
        raise KeyError("a bug\nwith a second line")

    monkeypatch.setattr(study.commands.analyze, "run", broken)
    assert main(["analyze", str(tmp_path)]) == 1
    assert "tacnav analyze: error: 'a bug" in _err(capsys)
