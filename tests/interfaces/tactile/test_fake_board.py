"""The fake board: its bytes and faults, read by the real serial driver through a pty and a socket."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from interfaces.errors import SensorDisconnectedError, SensorTimeoutError
from interfaces.tactile.fake_board import BoardFaults, DeadTaxel, FakeBoard, FakeSkin, FramePort, parse_dead_taxel
from interfaces.tactile.fake_hand import GripRenderer, HandScript, ScriptedHand
from interfaces.tactile.fake_ports import ListenPort, PtyPort, parse_listen_address
from interfaces.tactile.serial_sensor import SerialTactileSensor
from interfaces.tactile.sim_source import sim_tare
from interfaces.tactile.skin import participant_grip
from interfaces.tactile.wire import BINARY_FRAME_SIZE, decode_all

HELD = np.full((11, 5), 0.5)


def board(fmt: str = "binary", seed: int = 0, **faults: object) -> FakeBoard:
    return FakeBoard(fmt, BoardFaults(**faults), np.random.default_rng(seed))  # type: ignore[arg-type]


def test_clean_frames_decode_to_the_counts_with_consecutive_sequence_numbers() -> None:
    b = board()
    out = [b.encode(HELD) for _ in range(3)]
    frames, stats = decode_all(b"".join(o.data for o in out), "binary")
    assert [f.seq for f in frames] == [0, 1, 2] and stats.dropped == 0 and stats.garbage_bytes == 0
    assert np.all(frames[0].values == 700)  # 200 + 1000 * 0.5: what sim_tare undoes


def test_dead_taxels_read_the_baseline_or_full_scale() -> None:
    b = board(dead_taxels=(DeadTaxel(3, 2), DeadTaxel(7, 4, "short")))
    counts = b.counts(HELD)
    assert counts[3, 2] == 200 and counts[7, 4] == 4095 and counts[0, 0] == 700
    assert parse_dead_taxel("7,4:short") == DeadTaxel(7, 4, "short") and parse_dead_taxel("3,2").kind == "open"
    for bad in ("11,0", "3", "3,2:loose", "a,b"):
        with pytest.raises(ValueError, match=rf"dead taxel '{bad}': expected ROW,COL\[:open\|:short\]"):
            parse_dead_taxel(bad)


def test_each_fault_is_what_the_host_decoder_counts() -> None:
    b = board(seed=3, garbage_rate=0.2, drop_rate=0.1, crc_errors=0.1)
    out = [b.encode(HELD) for _ in range(2000)]
    frames, stats = decode_all(b"".join(o.data for o in out), "binary")
    garbage = sum(len(o.garbage) for o in out)
    dropped = sum(o.frame is None for o in out)
    corrupted = sum(o.corrupted for o in out)
    assert 150 < dropped < 250 and 150 < corrupted < 250 and garbage > 0
    assert b"\xaa" not in b"".join(o.garbage for o in out)  # no false sync in the noise
    assert stats.crc_errors == corrupted and stats.length_errors == 0
    assert stats.frames == 2000 - dropped - corrupted
    good = [k for k, o in enumerate(out) if o.frame is not None and not o.corrupted]
    missing = sum(o.frame is None or o.corrupted for o in out[good[0]:good[-1]])
    assert stats.frames_lost == missing  # both are sequence gaps for the host (between its first and last frame)
    assert stats.garbage_bytes == garbage + corrupted * (BINARY_FRAME_SIZE - 1)  # a bad frame is skipped byte by byte


def test_text_lines_and_their_noise() -> None:
    b = board("text", seed=1, garbage_rate=0.5)
    out = [b.encode(HELD) for _ in range(200)]
    frames, stats = decode_all(b"".join(o.data for o in out), "text")
    assert len(frames) == 200 and all(o.garbage.endswith(b"\n") for o in out if o.garbage)  # the lines survive
    assert stats.malformed + stats.length_errors == sum(bool(o.garbage) for o in out)
    with pytest.raises(ValueError, match="crc_errors needs the binary format"):
        board("text", crc_errors=0.1)


@pytest.mark.parametrize(
    ("faults", "message"),
    [
        ({"drop_rate": 1.5}, r"drop_rate = 1\.5: expected a probability per frame in \[0, 1\]"),
        ({"garbage_rate": float("nan")}, r"garbage_rate = nan"),
        ({"unplug_after_s": -1.0}, r"unplug_after_s = -1\.0: expected seconds >= 0"),
        ({"stall_for_s": -2.0}, r"stall_for_s = -2\.0: expected seconds >= 0 \(or inf\)"),
    ],
)
def test_bad_faults_are_refused(faults: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        BoardFaults(**faults)  # type: ignore[arg-type]


class Running:
    """A fake skin in a thread (rate 200 Hz: a short test) and a way to stop it."""

    def __init__(self, port: FramePort, b: FakeBoard, script: str = "0 neutral\n") -> None:
        rng = np.random.default_rng(0)
        hand = ScriptedHand(HandScript.parse(script), start=time.monotonic())
        self.events: list[str] = []
        self.skin = FakeSkin(port, b, hand, GripRenderer(participant_grip(1), rng), rate_hz=200.0, jitter_s=0.0005,
                             rng=rng, on_event=self.events.append)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.skin.run, args=(self.stop,), daemon=True)
        self.port = port

    def __enter__(self) -> Running:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        self.port.close()


@pytest.fixture
def pty_link(tmp_path: Path) -> Iterator[PtyPort]:
    port = PtyPort(tmp_path / "skin")
    yield port
    port.close()


def test_the_serial_driver_reads_the_fake_board_and_its_faults_through_a_pty(pty_link: PtyPort) -> None:
    b = board(seed=2, garbage_rate=0.05, drop_rate=0.05, crc_errors=0.05,
              dead_taxels=(DeadTaxel(3, 2), DeadTaxel(1, 1, "short")))
    sensor = SerialTactileSensor(pty_link.url, wire="binary", tare=sim_tare())  # open before the board's first frame
    with sensor:
        with Running(pty_link, b) as running:
            sensor.record_tare(50, scale=1 / 1000)
            frames = [sensor.read_frame() for _ in range(300)]
            running.stop.set()  # the board stops; its port stays
            running.thread.join(timeout=5)
            with pytest.raises(SensorTimeoutError, match="no valid tactile frame"):  # everything the board sent is read
                while True:
                    frames.append(sensor.read_frame())
        stats = sensor.stats
        assert sensor.dead_taxels == [(1, 1), (3, 2)]
    assert all(frames[k].t < frames[k + 1].t for k in range(len(frames) - 1))
    sent = b.stats
    assert sent.crc_corrupted > 0 and sent.frames_dropped > 0 and sent.garbage_bytes > 0 and sent.unsent == 0
    assert stats.frames == 50 + len(frames) == sent.frames_sent - sent.crc_corrupted
    assert stats.crc_errors == sent.crc_corrupted and stats.length_errors == 0
    assert stats.garbage_bytes == sent.garbage_bytes + sent.crc_corrupted * (BINARY_FRAME_SIZE - 1)
    # gaps: every dropped or corrupted frame after the first good one and before the last
    assert sent.frames_dropped + sent.crc_corrupted - 3 <= stats.frames_lost <= sent.frames_dropped + sent.crc_corrupted


def test_unplug_and_replug_under_the_same_name(pty_link: PtyPort) -> None:
    b = board(unplug_after_s=0.0, unplug_for_s=0.3)
    sensor = SerialTactileSensor(pty_link.url, wire="binary", tare=sim_tare())  # opened before the board runs
    with Running(pty_link, b) as running:
        with pytest.raises(SensorDisconnectedError, match="disconnected"):
            while True:
                sensor.read_frame()
        sensor.close()
        for _ in range(400):  # the link is back within 0.3 s; bounded, and no sleep: each try blocks on the port
            try:
                again = SerialTactileSensor(pty_link.url, wire="binary", tare=sim_tare())
                break
            except SensorDisconnectedError:
                running.stop.wait(0.01)
        with again:
            first = again.read_raw()[1]
        assert first.seq < 20  # the board restarted: its sequence numbers start again from 0
    assert b.stats.unplugs == 1 and any("plugged in again" in e for e in running.events)


def test_a_stall_times_out_and_frames_come_back(pty_link: PtyPort) -> None:
    b = board(stall_after_s=0.0, stall_for_s=0.5)
    with Running(pty_link, b) as running, SerialTactileSensor(pty_link.url, wire="binary", timeout_s=0.12) as sensor:
        with pytest.raises(SensorTimeoutError, match="no valid tactile frame"):
            sensor.read_frame()
        for _ in range(20):  # each read waits at most 0.12 s
            try:
                sensor.read_frame()
                break
            except SensorTimeoutError:
                continue
        else:
            pytest.fail("frames did not come back after the stall")
    assert b.stats.stalls == 1 and any("sending again" in e for e in running.events)


def test_a_loopback_socket_serves_socket_urls_and_unplugs() -> None:
    port = ListenPort("127.0.0.1", 0)
    assert port.url.startswith("socket://127.0.0.1:")
    b = board(unplug_after_s=0.5, unplug_for_s=30.0)
    with Running(port, b, "0 release\n0.2 speed_up\n"), SerialTactileSensor(port.url, wire="binary",
                                                                             tare=sim_tare()) as sensor:
        with pytest.raises(SensorDisconnectedError, match="disconnected"):
            while True:
                sensor.read_frame()
    with pytest.raises(SensorDisconnectedError, match="cannot open"):
        SerialTactileSensor(port.url)  # unplugged: the connection is refused


@pytest.mark.parametrize("address", ["0.0.0.0:7000", "192.168.1.5:7000", "example.org:7000"])
def test_the_socket_never_leaves_loopback(address: str) -> None:
    with pytest.raises(ValueError, match=rf"listen address '{address}'"):
        parse_listen_address(address)
    assert parse_listen_address("localhost:7000") == ("127.0.0.1", 7000)
    assert parse_listen_address("127.0.0.2:0") == ("127.0.0.2", 0)


def test_what_the_hand_holds_reaches_the_host(pty_link: PtyPort) -> None:
    with Running(pty_link, board(), "0 release\n0.3 speed_up\n"), \
            SerialTactileSensor(pty_link.url, wire="binary", tare=sim_tare()) as sensor:
        totals = [float(sensor.read_frame().taxels.sum()) for _ in range(200)]
    assert min(totals[:10]) < 2.0 and min(totals[-20:]) > 4.0  # off the handle, then the speed_up grip
