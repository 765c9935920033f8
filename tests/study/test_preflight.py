"""Preflight (``tacnav check`` and the session's own): real stand-ins, a pty streaming frames and
``tacnav fake-stretch`` over DDS on loopback."""

from __future__ import annotations

import json
import os
import threading
import time
import tty
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from interfaces.tactile.wire import encode_binary
from study.cli import main
from study.preflight import CheckResult, PreflightReport

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


class StreamingSkin:
    """A pseudo-terminal fed at 50 Hz like the NUCLEO board; ``corrupt(i)`` / ``skip(i)`` spoil frame i."""

    def __init__(self, *, corrupt: Callable[[int], bool] = lambda i: False,
                 skip: Callable[[int], bool] = lambda i: False, shorted: tuple[int, ...] = ()) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.url = os.ttyname(self.slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(corrupt, skip, shorted), daemon=True)
        self._thread.start()

    def _run(self, corrupt: Callable[[int], bool], skip: Callable[[int], bool], shorted: tuple[int, ...]) -> None:
        rng = np.random.default_rng(0)
        i = 0
        while not self._stop.wait(0.02):  # the board's 50 Hz frame period
            values = 500 + rng.integers(-3, 4, 55)
            values[list(shorted)] = 4095
            frame = bytearray(encode_binary(i & 0xFFFF, values))
            if corrupt(i):
                frame[40] ^= 0xFF
            if not skip(i):
                try:
                    os.write(self.master, bytes(frame))
                except OSError:
                    return
            i += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        os.close(self.master)
        os.close(self.slave)


@pytest.fixture
def skin() -> Iterator[Callable[..., StreamingSkin]]:
    made: list[StreamingSkin] = []

    def make(**kwargs: object) -> StreamingSkin:
        made.append(StreamingSkin(**kwargs))  # type: ignore[arg-type]
        return made[-1]

    yield make
    for s in made:
        s.close()


def _check(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, dict]:
    code = main(["check", "--protocol", str(PILOT), *args, "--json"])
    return code, json.loads(capsys.readouterr().out)


def _row(report: dict, name: str) -> dict:
    return next(c for c in report["checks"] if c["name"] == name)


def test_check_against_fake_stretch_and_a_streaming_skin(
    fake_stretch, dds_domain: int, skin, capsys: pytest.CaptureFixture[str]  # noqa: ANN001
) -> None:
    fake_stretch()  # position mode, like stretch_driver: the check must get navigation mode itself
    board = skin(shorted=(7,))
    code, report = _check(capsys, "--robot", "dds", "--domain", str(dds_domain), "--sensor", board.url)
    assert code == 0 and report["ok"], report
    robot = _row(report, "robot")
    assert robot["status"] == "pass" and robot["figures"]["navigation_mode"] is True
    assert robot["figures"]["runstopped"] is False and robot["figures"]["odometry_hz"] > 15
    assert f"dds domain {dds_domain}: odometry" in robot["summary"] and "CYCLONEDDS_URI=" in robot["summary"]
    sensor = _row(report, "sensor")
    assert sensor["status"] == "warn", sensor  # taxel 7 = (1, 2) is shorted: dead, a warning
    assert sensor["figures"]["dead_taxels"] == [[1, 2]] and sensor["figures"]["crc_errors"] == 0
    assert sensor["figures"]["frame_hz"] >= 40.5 and sensor["figures"]["frames_lost"] == 0
    assert _row(report, "disk")["status"] == "pass"


def test_check_with_no_robot_names_the_domain_and_the_profile(
    dds_domain: int, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["check", "--protocol", str(PILOT), "--robot", "dds", "--domain", str(dds_domain), "--sensor", "sim"])
    out = capsys.readouterr().out
    assert code == 4
    robot = next(line for line in out.splitlines() if line.startswith("robot"))
    assert "FAIL" in robot and "no odometry within 2.0 s" in robot
    assert f"DDS domain {dds_domain}" in robot and "CYCLONEDDS_URI=" in robot and "loopback only" in robot
    assert out.splitlines()[-1] == "preflight FAILED: robot"


@pytest.mark.parametrize(
    ("spoil", "message"),
    [
        ({"corrupt": lambda i: i % 10 == 3}, "bad frames (CRC, length, format): more than 1 %"),
        ({"skip": lambda i: i % 10 == 3}, "frames lost: more than 1 %"),
    ],
)
def test_a_sensor_with_errors_or_gaps_fails(skin, capsys: pytest.CaptureFixture[str], spoil: dict,  # noqa: ANN001
                                            message: str) -> None:
    board = skin(**spoil)
    code, report = _check(capsys, "--robot", "sim", "--sensor", board.url)
    sensor = _row(report, "sensor")
    assert code == 4 and sensor["status"] == "fail" and message in sensor["summary"], sensor


def test_a_silent_or_missing_sensor_and_missing_devices_fail(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, report = _check(capsys, "--robot", "sim", "--sensor", str(tmp_path / "ttyNONE"), "--joystick", "--microphone")
    assert code == 4
    assert "cannot open tactile sensor port" in _row(report, "sensor")["summary"]
    assert "no joystick found" in _row(report, "joystick")["summary"]  # SDL sees none here
    assert "cannot open the microphone" in _row(report, "microphone")["summary"]  # no PyAudio, no sound card
    assert _row(report, "robot")["summary"].startswith("simulated robot")


def test_a_silent_sensor_fails(capsys: pytest.CaptureFixture[str]) -> None:
    master, slave = os.openpty()  # a port that is there but sends nothing
    try:
        code, report = _check(capsys, "--robot", "sim", "--sensor", os.ttyname(slave))
    finally:
        os.close(master)
        os.close(slave)
    assert code == 4 and "no valid tactile frame" in _row(report, "sensor")["summary"] and "for 1 s" in _row(
        report, "sensor")["summary"]


def test_joystick_check_names_the_stick() -> None:
    from interfaces.sdl_virtual import VirtualJoystick
    from study.preflight_checks import check_joystick
    from study.protocol import load_protocol

    with VirtualJoystick(n_axes=4):
        result = check_joystick(load_protocol(PILOT))
    assert result.status == "pass" and result.figures["axes"] == 4, result
    assert result.figures["name"] and f"{result.figures['name']!r}, 4 axes" == result.summary


def test_report_table_and_verdict() -> None:
    report = PreflightReport((CheckResult("robot", "pass", "ok"), CheckResult("sensor", "warn", "a dead taxel"),
                              CheckResult("disk", "fail", "0.1 GiB free")))
    assert not report.ok and report.one_line() == "disk: 0.1 GiB free"
    assert report.table().splitlines()[-1] == "preflight FAILED: disk"
    assert PreflightReport(report.checks[:2]).ok


def test_microphone_level_in_dbfs() -> None:
    from interfaces.voice import pcm16_dbfs

    full = np.array([32767, -32768] * 100, dtype="<i2").tobytes()
    assert pcm16_dbfs(full) == pytest.approx(0.0, abs=1e-3)
    half = np.array([16384, -16384] * 100, dtype="<i2").tobytes()
    assert pcm16_dbfs(half) == pytest.approx(20 * np.log10(0.5), abs=1e-3)
    assert pcm16_dbfs(b"\x00\x00" * 10) == -np.inf and pcm16_dbfs(b"") == -np.inf


# -- the session's preflight ---------------------------------------------------------


def test_a_failed_session_preflight_registers_nothing(
    tmp_path: Path, dds_domain: int, capsys: pytest.CaptureFixture[str]
) -> None:
    from study.protocol import load_protocol
    from study.registry import StudyFolder

    # a new folder: not even the study folder is made
    code = main(["session", "--protocol", str(PILOT), "--participant", "P01", "--robot", "dds", "--domain",
                 str(dds_domain), "--sensor", str(tmp_path / "ttyNONE"), "--out", str(tmp_path / "new")])
    captured = capsys.readouterr()
    assert code == 4 and not (tmp_path / "new").exists()
    assert captured.err.startswith(
        "tacnav session: error: preflight failed, nothing was registered: robot: no odometry")
    assert "preflight FAILED: robot, sensor" in captured.out
    # an existing study: no row, no folder, no Latin-square row spent
    study = StudyFolder.open_or_create(tmp_path / "s", load_protocol(PILOT), simulated=False)
    study.register("P01", simulated=False)
    before = (tmp_path / "s" / "participants.tsv").read_bytes()
    code = main(["session", "--protocol", str(PILOT), "--participant", "P02", "--robot", "dds", "--domain",
                 str(dds_domain), "--sensor", str(tmp_path / "ttyNONE"), "--out", str(tmp_path / "s")])
    assert code == 4
    assert (tmp_path / "s" / "participants.tsv").read_bytes() == before
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == [
        "dataset_description.json", "participants.json", "participants.tsv", "protocol.toml", "sub-P01"]
    assert study.register("P02", simulated=False).order_index == 1  # the row P02 would have had is still free


def test_the_session_runs_its_preflight_before_registering(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The order: preflight (here the disk check fails) before the folder and the row exist."""
    import study.preflight_checks as checks

    monkeypatch.setattr(checks, "MIN_FREE_BYTES", 1 << 62)
    code = main(["session", "--protocol", str(PILOT), "--participant", "DRY01", "--robot", "sim",
                 "--simulate-participant", "--out", str(tmp_path / "s")])
    assert code == 4 and "disk: " in capsys.readouterr().err and not (tmp_path / "s").exists()


def test_check_fails_while_the_robots_runstop_is_pressed(
    fake_stretch, dds_domain: int, capsys: pytest.CaptureFixture[str]  # noqa: ANN001
) -> None:
    """A pressed runstop (someone's /runstop call over DDS) fails the robot check: a session must not start."""
    pytest.importorskip("cyclonedds", reason="the dds link needs cyclonedds")
    from cyclonedds.domain import DomainParticipant

    from interfaces.stretch.dds_service import SetBoolClient

    fake_stretch("--mode", "navigation")
    operator = SetBoolClient(DomainParticipant(dds_domain), "/runstop")
    assert operator.call(5.0, data=True) == (True, "is_runstopped: True")
    code, report = _check(capsys, "--robot", "dds", "--domain", str(dds_domain), "--sensor", "sim")
    robot = _row(report, "robot")
    assert code == 4 and robot["status"] == "fail", robot
    assert robot["figures"]["runstopped"] is True and "release the runstop" in robot["summary"]


def test_check_fails_on_slow_odometry_and_no_navigation_mode(
    dds_domain: int, capsys: pytest.CaptureFixture[str]
) -> None:
    """A faulty driver over real DDS: /odom at 5 Hz (the protocol expects 30) and no navigation-mode service."""
    pytest.importorskip("cyclonedds", reason="the dds link needs cyclonedds")
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    from interfaces.stretch import dds_messages as msg

    dp = DomainParticipant(dds_domain)
    writer = DataWriter(dp, Topic(dp, "rt/odom", msg.Odometry), Qos(
        Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10),
        Policy.DataRepresentation(use_cdrv0_representation=True)))
    stop = threading.Event()

    def publish() -> None:  # the faulty driver's 5 Hz stream, wall-clock stamps as ROS sends them
        while not stop.wait(0.2):
            now = time.time_ns()
            m = msg.Odometry()
            m.header.stamp = msg.Time(now // 10**9, now % 10**9)
            writer.write(m)

    driver = threading.Thread(target=publish, daemon=True)
    driver.start()
    try:
        code, report = _check(capsys, "--robot", "dds", "--domain", str(dds_domain), "--sensor", "sim")
    finally:
        stop.set()
        driver.join(timeout=5)
    robot = _row(report, "robot")
    assert code == 4 and robot["status"] == "fail", robot
    assert 0 < robot["figures"]["odometry_hz"] < 15 and robot["figures"]["navigation_mode"] is not True
    assert "odometry too slow (at least 15 Hz needed)" in robot["summary"]
    assert "the driver did not confirm navigation mode" in robot["summary"]
