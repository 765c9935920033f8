"""Provenance in session.json and a per-session INFO log with ISO time stamps in the participant's folder."""

from __future__ import annotations

import json
import logging
import re
import subprocess
from pathlib import Path

import pytest

from study.cli import main
from study.preflight import CheckResult, PreflightReport
from study.protocol import load_protocol
from study.provenance import KEY_DEPENDENCIES, collect_provenance, git_commit
from study.session_log import session_log

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"
ISO_LINE = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z (INFO|WARNING|ERROR|CRITICAL) [\w.]+: ")


def _small(tmp_path: Path) -> Path:
    text = PILOT.read_text().replace("samples_per_intent = 40", "samples_per_intent = 8")
    text = text.replace("cv_folds = 5 ", "cv_folds = 4 ").replace("timeout_s = 300.0", "timeout_s = 10.0")
    text = text.replace('conditions = ["voice", "joystick", "tactile"]', 'conditions = ["joystick"]')
    text = text[: text.index("[conditions.tactile]")] + text[text.index("[conditions.joystick]"):]
    text = text[: text.index("[conditions.voice]")] + text[text.index("[task]"):]
    out = tmp_path / "small.toml"
    out.write_text(text)
    return out


@pytest.fixture(scope="module")
def dry_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("prov")
    out = tmp / "dry"
    assert main(["session", "--protocol", str(_small(tmp)), "--participant", "DRY01", "--robot", "sim",
                 "--simulate-participant", "--pace", "0", "--out", str(out)]) == 0
    return out / "sub-DRY01"


def test_session_json_records_provenance(dry_session: Path) -> None:
    session = json.loads((dry_session / "session.json").read_text())
    [record] = session["provenance"]
    assert re.fullmatch(r"\d+\.\d+.*", record["tacnav_version"])
    assert record["git_commit"] == "unknown" or re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", record["git_commit"])
    assert record["python"].count(".") == 2 and record["os"]
    assert set(record["dependencies"]) == set(KEY_DEPENDENCIES) and record["dependencies"]["numpy"][0].isdigit()
    assert (record["link"], record["sensor"]) == ("sim", "sim")
    assert record["simulated_components"] == ["robot", "sensor", "participant"] and record["dry_run"] is True
    protocol_copy = dry_session.parent / "protocol.toml"
    import hashlib

    assert record["protocol_sha256"] == hashlib.sha256(protocol_copy.read_bytes()).hexdigest()
    assert [c["name"] for c in record["preflight"]] == ["robot", "sensor", "disk"]
    assert record["started_wall"].endswith("Z")


def test_the_session_log_has_iso_stamped_info_lines(dry_session: Path) -> None:
    lines = (dry_session / "sub-DRY01_session.log").read_text().splitlines()
    assert lines and all(ISO_LINE.match(line) for line in lines), lines[:5]
    assert any(" INFO study.runner: DRY01 joystick: " in line for line in lines), lines
    assert any(" INFO tacnav.session: stage: calibration" in line for line in lines), lines


def test_provenance_of_a_dds_session_with_its_preflight(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CYCLONEDDS_URI", "file:///etc/lab-cyclonedds.xml")
    sensor = {"url": "/dev/ttyACM0", "frame_hz": 50.1, "crc_errors": 0, "seq_gaps": 1, "dead_taxels": [[1, 2]]}
    report = PreflightReport((
        CheckResult("robot", "pass", "dds domain 7: odometry 30.0 Hz", {"odometry_hz": 30.0}),
        CheckResult("sensor", "warn", "/dev/ttyACM0: 50.1 Hz", sensor),
        CheckResult("joystick", "pass", "'Xbox pad', 6 axes", {"name": "Xbox pad", "axes": 6}),
        CheckResult("microphone", "pass", "'USB mic': level -41.0 dBFS", {"name": "USB mic", "level_dbfs": -41.0}),
    ))
    record = collect_provenance(protocol=load_protocol(PILOT), link="dds", sensor="/dev/ttyACM0", domain=7,
                                simulated_components=(), dry_run=False, preflight=report)
    assert (record["dds_domain"], record["dds_profile"]) == (7, "file:///etc/lab-cyclonedds.xml")
    assert record["sensor_preflight"] == sensor and record["joystick"] == "Xbox pad"
    assert record["microphone"] == {"name": "USB mic", "level_dbfs": -41.0}
    assert record["robot_preflight"] == {"odometry_hz": 30.0}
    assert [(c["name"], c["status"]) for c in record["preflight"]] == [
        ("robot", "pass"), ("sensor", "warn"), ("joystick", "pass"), ("microphone", "pass")]
    assert record["simulated_components"] == [] and record["dry_run"] is False


def test_git_commit_outside_a_checkout_is_unknown(tmp_path: Path) -> None:
    assert git_commit(tmp_path) == "unknown"


def test_git_commit_of_code_inside_another_repository_is_unknown(tmp_path: Path) -> None:
    """An install under some project's checkout (its .venv) must not record that project's commit."""
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@example.org"]
    subprocess.run([*git, "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "README").write_text("another project\n")
    subprocess.run([*git, "-C", str(tmp_path), "add", "README"], check=True)
    subprocess.run([*git, "-C", str(tmp_path), "commit", "-qm", "x"], check=True)
    installed = tmp_path / ".venv" / "lib" / "site-packages"
    installed.mkdir(parents=True)
    assert re.fullmatch(r"[0-9a-f]{40}", git_commit(tmp_path))  # the project's own checkout
    assert git_commit(installed) == "unknown"


def test_session_log_keeps_the_console_quiet(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    console = logging.StreamHandler()
    console.setLevel(logging.WARNING)
    root = logging.getLogger()
    root.addHandler(console)
    try:
        with session_log(tmp_path / "s.log"):
            logging.getLogger("study.x").info("to the file only")
            logging.getLogger("study.x").warning("to both")
        logging.getLogger("study.x").info("after: nowhere")
    finally:
        root.removeHandler(console)
    text = (tmp_path / "s.log").read_text()
    assert "to the file only" in text and "to both" in text and "after" not in text
    err = capsys.readouterr().err
    assert "to both" in err and "to the file only" not in err
