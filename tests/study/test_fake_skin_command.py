"""``tacnav fake-skin`` as a process: its port, its hand, its faults, Ctrl-C; read by the real serial driver."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import termios
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from interfaces.errors import SensorDisconnectedError
from interfaces.tactile.serial_sensor import SerialTactileSensor
from interfaces.tactile.sim_source import sim_tare


def test_script_on_a_pty_unplug_replug_and_ctrl_c(tmp_path: Path, fake_skin: Callable[..., Any]) -> None:
    script = tmp_path / "hand.txt"
    script.write_text("0 release\n1 speed_up\n")
    skin = fake_skin("--script", str(script), "--link", str(tmp_path / "skin"), "--unplug-after", "3",
                     "--unplug-for", "0.5")
    assert skin.url == str(tmp_path / "skin") and os.readlink(skin.url).startswith("/dev/pts/")
    with SerialTactileSensor(skin.url, wire="binary", tare=sim_tare()) as sensor:
        totals = []
        with pytest.raises(SensorDisconnectedError, match="disconnected"):
            while True:
                totals.append(float(sensor.read_frame().taxels.sum()))
    assert 100 <= len(totals) <= 200  # about 3 s at 50 Hz
    assert max(totals[:25]) < 2.0 and min(totals[-25:]) > 4.0  # off the handle, then the speed_up grip
    lines = [skin.next_line() for _ in range(3)]
    assert "host opened" in lines[0] and "unplugged" in lines[1] and "plugged in again" in lines[2], lines
    assert re.search(r"\[t_mono \d+\.\d{3}\]$", lines[1].rstrip()), lines[1]  # the session logs' clock
    with SerialTactileSensor(skin.url, wire="binary", tare=sim_tare()) as sensor:  # the same name after re-plug
        assert sensor.read_raw()[1].seq < 50  # the board restarted
    code, out = skin.interrupt()
    assert code == 0 and re.search(r"stopped after [\d.]+ s: \d+ frames sent, .* 1 unplugs", out), out
    assert not (tmp_path / "skin").exists()  # the symlink goes with the board


def test_text_lines_on_a_loopback_socket(fake_skin: Callable[..., Any]) -> None:
    skin = fake_skin("--listen", "127.0.0.1:0", "--text", "--dead-taxels", "4,1")
    assert skin.url.startswith("socket://127.0.0.1:")
    with SerialTactileSensor(skin.url, wire="text", tare=sim_tare()) as sensor:
        sensor.record_tare(50, scale=1 / 1000)
        for _ in range(100):
            sensor.read_frame()
        assert sensor.stats.dropped == 0
    code, _ = skin.interrupt()
    assert code == 0


def test_a_non_loopback_address_is_refused_with_one_line() -> None:
    proc = subprocess.run([sys.executable, "-m", "study.cli", "fake-skin", "--listen", "0.0.0.0:7000"],
                          capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().splitlines() == [
        "tacnav fake-skin: error: listen address '0.0.0.0:7000' is not on loopback: the fake skin only listens "
        "on 127.0.0.0/8 (e.g. 127.0.0.1:7000)"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--listen", "10.1.2.3:7000"], r"listen address '10\.1\.2\.3:7000' is not on loopback"),
        (["--listen", "7000"], r"listen address '7000': expected HOST:PORT"),
        (["--drop-rate", "1.5"], r"--drop-rate 1\.5: expected a probability per frame in \[0, 1\]"),
        (["--unplug-after", "-2"], r"--unplug-after -2\.0: expected seconds >= 0"),
        (["--text", "--crc-errors", "0.1"], r"--crc-errors needs binary frames"),
        (["--dead-taxels", "12,0"], r"dead taxel '12,0': expected ROW,COL"),
        (["--keys"], r"--keys needs a terminal on stdin"),
        (["--keys", "--script", "h.txt"], r"--keys is a hand of its own"),
        (["--script", "/nonexistent/hand.txt"], r"cannot read the hand script '/nonexistent/hand\.txt'"),
        (["--rate", "0"], r"frame rate 0\.0 Hz: expected 1 to 1000"),
    ],
)
def test_bad_options_are_one_line_errors(args: list[str], message: str, capsys: pytest.CaptureFixture[str],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    from study.cli import main

    monkeypatch.setattr(sys, "stdin", open(os.devnull))  # not a terminal
    assert main(["fake-skin", *args]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and re.search(message, err), err


def test_live_keys_from_a_terminal(tmp_path: Path, fake_skin: Callable[..., Any]) -> None:
    master, slave = os.openpty()  # the operator's terminal
    before = termios.tcgetattr(slave)
    try:
        skin = fake_skin("--link", str(tmp_path / "skin"), stdin=slave)  # keys: the default on a terminal
        with SerialTactileSensor(skin.url, wire="binary", tare=sim_tare()) as sensor:
            assert sum(float(sensor.read_frame().taxels.sum()) for _ in range(25)) / 25 < 2.0  # off until a key
            held = []
            for _ in range(40):  # a held key: the terminal repeats it
                os.write(master, b"w")
                held.append(float(sensor.read_frame().taxels.sum()))
                sensor.read_frame()
            assert min(held[-10:]) > 4.0
            os.write(master, b"x")  # let go
            sensor.reset_input()
            released = [float(sensor.read_frame().taxels.sum()) for _ in range(40)]
            assert sum(released[-10:]) / 10 < 2.0
        os.write(master, b"q")
        code, out = skin.wait()
        assert code == 0 and "stopped after" in out
        assert termios.tcgetattr(slave)[3] == before[3]  # the terminal's modes are restored
    finally:
        os.close(master)
        os.close(slave)
