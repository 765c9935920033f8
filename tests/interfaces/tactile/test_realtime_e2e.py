"""End to end in real time: simulated participant -> pty -> serial driver -> decoder -> controller.

A writer thread plays a simulated participant's frames (binary wire format) into
a pseudo-terminal at 50 Hz; the live controller's reader thread reads them with
the real serial driver; the decoder runs the CK-SVM trained on that participant's
own calibration set; the test polls the controller at 20 Hz like the trial loop
and checks the velocity sequence, then unplugs the port.
"""

from __future__ import annotations

import os
import threading
import time
import tty
from typing import Any

import numpy as np
import pytest

from interfaces.tactile import grip_dataset, make_intent_classifier
from interfaces.tactile.controller import LiveTactileController, TactileConfig, TactileController
from interfaces.tactile.serial_sensor import SerialTactileSensor
from interfaces.tactile.sim_source import SimulatedTactileSource, encode_frames, sim_tare
from interfaces.tactile.skin import participant_grip
from interfaces.types import Intent, TactileFrame, Velocity

PARTICIPANT = 2
L, R, S, X, N = Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP, Intent.STOP, Intent.NEUTRAL
SCHEDULE = [(0.0, N), (1.5, L), (4.0, S), (9.5, X), (12.0, S), (15.0, R), (17.5, None)]
DURATION = 19.0
RATE_HZ = 50.0  # the simulated board's frame rate: frame ``seq`` was taken at ``seq / RATE_HZ`` s


class StampedSink:
    """An event sink that stamps each event with the sensor time of the last frame the controller took.

    The sensor's own time line (``seq / RATE_HZ``) is what the schedule is written in, so the checks
    below hold however late a loaded machine runs the writer, the reader or the polls.
    """

    def __init__(self) -> None:
        self.core: TactileController | None = None
        self.events: list[tuple[float, float, str, dict[str, Any]]] = []
        self.faulted = threading.Event()
        self._lock = threading.Lock()

    def __call__(self, kind: str, /, **fields: Any) -> None:
        frame = None if self.core is None else self.core.last_frame
        with self._lock:
            self.events.append((time.monotonic(), sensor_time(frame), kind, fields))
        if kind == "fault":
            self.faulted.set()

    def of_kind(self, kind: str) -> list[tuple[float, float, dict[str, Any]]]:
        with self._lock:
            return [(t, s, f) for t, s, k, f in self.events if k == kind]


def sensor_time(frame: TactileFrame | None) -> float:
    """When the board took ``frame`` on the schedule's time line, s (-1 before the first frame)."""
    return -1.0 if frame is None else frame.seq / RATE_HZ


def test_participant_through_the_pty_to_velocities() -> None:
    X_cal, y_cal = grip_dataset(PARTICIPANT)
    classifier = make_intent_classifier("ck-svm", random_state=0).fit(X_cal, y_cal)
    frames = list(SimulatedTactileSource(participant_grip(PARTICIPANT), SCHEDULE, DURATION, seed=0))
    wire = list(encode_frames(frames))

    master, slave = os.openpty()
    tty.setraw(slave)
    port = os.ttyname(slave)
    sink = StampedSink()
    # Silence limits raised from 0.12 s (driver) and 0.2 s (controller) to 2 s: here a machine held up
    # for a moment must not halt the robot mid-schedule. Those limits are checked on injected clocks
    # (test_serial_sensor.py, test_tactile_controller.py); the unplug below is a disconnect, not silence.
    core = TactileController(TactileConfig(sensor_silence_s=2.0), classifier, events=sink)
    sink.core = core
    live = LiveTactileController(
        core, lambda: SerialTactileSensor(port, wire="binary", tare=sim_tare(), timeout_s=2.0)
    )
    started = threading.Event()
    finished = threading.Event()
    timeline: dict[str, float] = {}

    def writer() -> None:
        started.wait(timeout=5)
        t0 = time.monotonic()
        for t, data in wire:
            delay = t0 + t - time.monotonic()
            if delay > 0:
                finished.wait(delay)  # the sensor's own pace, 50 Hz
            os.write(master, data)
        timeline["unplug"] = time.monotonic()
        os.close(master)  # the USB cable is pulled
        finished.set()

    thread = threading.Thread(target=writer, daemon=True)
    live.start()
    thread.start()
    polls: list[tuple[float, Velocity]] = []  # (sensor time of the last frame taken, velocity)

    def poll() -> None:
        taken = live.snapshot()[3]  # first: the velocity below already knows at least this frame
        polls.append((sensor_time(taken), live.poll(time.monotonic())))

    try:
        started.set()
        pace = threading.Event()
        while not finished.is_set():
            poll()
            pace.wait(0.05)  # the trial loop's 20 Hz
        # Generous bound (10x the 200 ms the driver promises): the unplug is reported at all.
        assert sink.faulted.wait(timeout=2.0)
        poll()
    finally:
        live.stop()
        thread.join(timeout=5)
        os.close(slave)

    t = np.array([p[0] for p in polls])
    lin = np.array([p[1].linear for p in polls])
    ang = np.array([p[1].angular for p in polls])

    def during(a: float, b: float) -> np.ndarray:
        return (t >= a) & (t < b)

    # Limits hold throughout: no reverse, no more than 0.15 m/s or 0.15 rad/s.
    assert lin.min() >= 0.0 and lin.max() <= 0.15 + 1e-12 and np.abs(ang).max() <= 0.15 + 1e-12
    # turn_left: +0.15 rad/s (REP-103, positive is left)
    assert np.any(np.isclose(ang[during(1.5, 4.0)], 0.15))
    # speed_up held 5.5 s: 0.01 m/s per emitted step, capped at 0.15
    assert lin[during(4.0, 9.5)].max() == pytest.approx(0.15)
    assert np.all(np.diff(lin[during(4.0, 9.5)]) >= -1e-12)  # speeds up, never down, while held
    # stop: linear and angular zero well before the segment ends
    assert np.all(lin[during(11.5, 12.0)] == 0.0) and np.all(ang[during(11.5, 12.0)] == 0.0)
    # speed_up again, then turn_right keeps the forward speed while turning
    turning = during(15.0, 17.5) & np.isclose(ang, -0.15)
    assert np.any(turning) and np.all(lin[turning] > 0.0)
    # grip released at 17.5 s: the robot stops (and only the release can zero the linear speed here).
    # How soon (300 ms) is checked on a manual clock in test_tactile_controller.py; here, the order.
    assert lin[during(17.3, 17.5)].max() > 0.0
    safety = sink.of_kind("safety")
    assert [f["reason"] for _, _, f in safety] == ["grip_released"]
    released = safety[0][1]
    assert 17.5 < released < DURATION  # after the hand left, before the stream ended
    later = t > released  # polls that had taken a frame after the release was noticed
    assert np.any(later) and np.all(lin[later] == 0.0) and np.all(ang[later] == 0.0)
    # intent events carry the filter's output and the raw classifier output
    intents = sink.of_kind("intent")
    assert {"turn_left", "turn_right", "speed_up", "stop"} <= {f["intent"] for _, _, f in intents}
    assert all(set(f) == {"intent", "raw"} for _, _, f in intents)
    # unplug: one typed fault, at the end of the stream (a pulled cable may drop the last frames
    # still in flight: the pty discards unread bytes when its master closes), and zero
    (fault_wall, fault_s, fault), *rest = sink.of_kind("fault")
    assert fault["reason"] == "sensor_disconnected" and rest == []
    assert sensor_time(frames[-1]) - 0.1 <= fault_s <= sensor_time(frames[-1])
    assert fault_wall - timeline["unplug"] < 2.0  # generous bound: 10x the 200 ms the driver promises
    assert polls[-1][1] == Velocity.ZERO
