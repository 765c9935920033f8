"""The real serial driver through a pseudo-terminal (and a TCP socket) fed by a writer thread."""

from __future__ import annotations

import os
import socket
import threading
import time
import tty
from collections.abc import Iterator

import numpy as np
import pytest

from interfaces.errors import SensorDisconnectedError, SensorTimeoutError
from interfaces.tactile.serial_sensor import SerialTactileSensor, Tare, compute_tare
from interfaces.tactile.wire import encode_binary, encode_text

BASE = np.full((11, 5), 200, dtype=np.uint16)


class Pty:
    """A pseudo-terminal: the driver opens ``name``; the test writes to ``master``."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.name = os.ttyname(self.slave)
        self.closed_at: float | None = None
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def write_in_thread(self, chunks: list[bytes], *, period_s: float = 0.0, unplug: bool = False) -> threading.Thread:
        def run() -> None:
            for chunk in chunks:
                if self._stop.is_set():
                    return
                os.write(self.master, chunk)
                if period_s:
                    time.sleep(period_s)  # the sensor's frame period, not a wait for a result
            if unplug:
                self.unplug()

        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        self._threads.append(thread)
        return thread

    def unplug(self) -> None:
        self.closed_at = time.monotonic()
        os.close(self.master)
        self.master = -1

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2)
        for fd in (self.master, self.slave):
            if fd >= 0:
                os.close(fd)


@pytest.fixture
def pty_port() -> Iterator[Pty]:
    port = Pty()
    yield port
    port.close()


def frame(seq: int, bump: int = 0) -> bytes:
    values = BASE.copy()
    values[3, 2] += bump
    return encode_binary(seq, values)


def test_frames_survive_corruption_truncation_and_gaps(pty_port: Pty) -> None:
    corrupt = bytearray(frame(2))
    corrupt[50] ^= 0xFF
    chunks = [
        b"\x13garbage\xaa",  # noise before the first frame
        frame(0),
        frame(1, bump=1000),
        bytes(corrupt),  # bad CRC: dropped
        frame(3)[:70],  # truncated: runs into the next frame
        frame(4),
        frame(9),  # 5..8 never sent: a sequence gap
        frame(10),
    ]
    tare = Tare(baseline=np.full((11, 5), 200.0), scale=np.full((11, 5), 1e-3))
    before = time.monotonic()
    with SerialTactileSensor(pty_port.name, wire="binary", tare=tare) as sensor:
        writer = pty_port.write_in_thread(chunks, period_s=0.005)
        frames = [sensor.read_frame() for _ in range(5)]
        writer.join(timeout=2)
        stats = sensor.stats
    after = time.monotonic()
    assert [f.seq for f in frames] == [0, 1, 4, 9, 10]
    assert frames[1].taxels[3, 2] == pytest.approx(1.0)  # (1200 - 200) * 1e-3
    assert frames[0].taxels.shape == (11, 5) and np.all(frames[0].taxels == 0.0)
    assert stats.crc_errors == 2  # the corrupted and the truncated frame
    assert stats.seq_gaps == 2 and stats.frames_lost == 2 + 4  # 2, 3 dropped; 5..8 never sent
    assert stats.garbage_bytes > 0
    times = [f.t for f in frames]
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    assert before <= times[0] and times[-1] <= after  # stamped on the monotonic clock, at arrival


class SteppingClock:
    """An injected clock that moves ``step`` s each time it is read: the driver's deadline, counted exactly."""

    def __init__(self, step: float) -> None:
        self.step = step
        self.readings = 0

    def now(self) -> float:
        self.readings += 1
        return self.readings * self.step


def test_unplug_raises_disconnected_at_the_next_read(pty_port: Pty) -> None:
    # The sensor's timeout is long: an unplug must raise as a disconnect at once, not wait for the timeout.
    with SerialTactileSensor(pty_port.name, timeout_s=30.0) as sensor:
        pty_port.write_in_thread([frame(0), frame(1)], period_s=0.02, unplug=True)
        assert sensor.read_frame().seq == 0
        assert sensor.read_frame().seq == 1
        with pytest.raises(SensorDisconnectedError, match="disconnected"):
            while True:
                sensor.read_frame()
        raised_at = time.monotonic()
    assert pty_port.closed_at is not None
    # Generous bound (10x the README's 200 ms; a loaded machine cannot miss it), far below the 30 s timeout.
    assert raised_at - pty_port.closed_at < 2.0


def test_silent_port_raises_timeout_when_its_clock_passes_the_deadline(pty_port: Pty) -> None:
    clock = SteppingClock(0.025)
    with SerialTactileSensor(pty_port.name, clock=clock) as sensor:  # default timeout 0.12 s
        writer = pty_port.write_in_thread([frame(0)])
        sensor.read_frame()
        writer.join(timeout=2)
        start = clock.readings
        with pytest.raises(SensorTimeoutError, match=r"no valid tactile frame .* for 0\.12 s"):
            sensor.read_frame()
    # Injected clock: one reading sets the deadline, then one per empty poll of the port; the error
    # comes at the first reading at or past the deadline (0.12 s / 0.025 s -> the 5th), not before or after.
    assert clock.readings - start == 1 + 5


def test_silent_port_raises_timeout_on_the_real_clock(pty_port: Pty) -> None:
    with SerialTactileSensor(pty_port.name) as sensor:
        writer = pty_port.write_in_thread([frame(0)])
        sensor.read_frame()
        writer.join(timeout=2)
        last = time.monotonic()
        with pytest.raises(SensorTimeoutError, match=r"no valid tactile frame .* for 0\.12 s"):
            sensor.read_frame()
        # Generous bound (10x the 200 ms the README promises): the read does not hang on a silent port.
        assert time.monotonic() - last < 2.0


def test_garbage_only_is_silence(pty_port: Pty) -> None:
    with SerialTactileSensor(pty_port.name, timeout_s=0.1) as sensor:
        pty_port.write_in_thread([b"\x00\x01\x02" * 50] * 20, period_s=0.01)
        with pytest.raises(SensorTimeoutError, match="bytes received"):
            sensor.read_frame()
        assert sensor.stats.garbage_bytes > 0


def test_text_lines_through_the_pty(pty_port: Pty) -> None:
    values = BASE.copy()
    values[10, 4] = 1500
    with SerialTactileSensor(pty_port.name, wire="auto") as sensor:
        pty_port.write_in_thread([b"1,2,3\n", encode_text(values), encode_text(BASE)])
        first, second = sensor.read_frame(), sensor.read_frame()
        assert sensor.stats.length_errors == 1
    assert (first.seq, second.seq) == (0, 1)
    assert first.taxels[10, 4] == pytest.approx(1500 / 4095)  # default tare: counts / full scale


def test_tare_and_dead_taxels(pty_port: Pty) -> None:
    rng = np.random.default_rng(0)
    rest = [BASE + rng.integers(0, 3, size=(11, 5)).astype(np.uint16) for _ in range(20)]
    for r in rest:
        r[0, 0] = 4095  # shorted taxel
    touch = BASE.copy()
    touch[0, 0] = 4095
    touch[5, 1] += 800
    with SerialTactileSensor(pty_port.name) as sensor:
        pty_port.write_in_thread([encode_binary(i, r) for i, r in enumerate(rest)] + [encode_binary(20, touch)])
        tare = sensor.record_tare(20, scale=1 / 800)
        pressed = sensor.read_frame()
        dead = sensor.dead_taxels
    assert tare.saturated == ((0, 0),)
    assert pressed.taxels[0, 0] == 0.0  # dead taxel reads zero
    assert pressed.taxels[5, 1] == pytest.approx(1.0, abs=0.01)
    assert abs(pressed.taxels[7, 3]) < 0.01
    # (0, 0) saturated; every taxel but (5, 1) never moved while (5, 1) did
    assert (0, 0) in dead and (5, 1) not in dead and len(dead) == 54


def test_compute_tare_checks_shape() -> None:
    with pytest.raises(ValueError, match=r"shape \(n >= 1, 11, 5\), got \(3, 5, 11\)"):
        compute_tare(np.zeros((3, 5, 11)))


def test_missing_port_is_a_typed_error(tmp_path) -> None:
    missing = str(tmp_path / "ttyACM9")
    with pytest.raises(SensorDisconnectedError, match="ttyACM9"):
        SerialTactileSensor(missing)


def test_socket_url_and_peer_closing() -> None:
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    opened = threading.Event()

    def serve() -> None:
        conn, _ = server.accept()
        opened.wait(timeout=5)  # pyserial drains the socket while opening
        conn.sendall(frame(41) + frame(42))
        conn.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        with SerialTactileSensor(f"socket://127.0.0.1:{port}", timeout_s=30.0) as sensor:
            opened.set()
            assert [sensor.read_frame().seq, sensor.read_frame().seq] == [41, 42]
            started = time.monotonic()
            with pytest.raises(SensorDisconnectedError, match="socket://"):
                sensor.read_frame()
            # Generous bound (10x 200 ms), far below the 30 s timeout: the closed peer is a disconnect at once.
            assert time.monotonic() - started < 2.0
    finally:
        thread.join(timeout=2)
        server.close()


def test_loop_url_opens() -> None:
    with (
        SerialTactileSensor("loop://", timeout_s=0.05) as sensor,
        pytest.raises(SensorTimeoutError, match=r"no valid tactile frame from 'loop://' for 0\.05 s \(0 bytes"),
    ):
        sensor.read_frame()
