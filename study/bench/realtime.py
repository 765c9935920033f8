"""Real-time figures the unit tests check only as orderings or generous bounds.

- ``sensor_silence_error_ms``: the serial driver on a pseudo-terminal that
  goes quiet after one frame; from that frame's arrival stamp (the driver's
  own) to :class:`~interfaces.errors.SensorTimeoutError`. The README promises
  200 ms (0.12 s timeout plus one 20 ms poll).
- ``sensor_unplug_error_ms``: from closing the pty's master (the cable
  pulled) to :class:`~interfaces.errors.SensorDisconnectedError`.
- ``trial_loop_*``: :func:`study.trial.run_trial` in real time (monotonic
  clock, the ``sim`` link, a fixed command, events, bag and trajectory written
  to a temporary folder); the rate and the gaps between ticks read from the
  trajectory's own stamps. The loop aims at 20 Hz (50 ms).
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
import tty
from pathlib import Path

import numpy as np

from interfaces.types import Velocity

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


def _frame() -> bytes:
    from interfaces.tactile.wire import encode_binary

    return encode_binary(0, np.full((11, 5), 200, dtype=np.uint16))


class _Pty:
    """A raw pseudo-terminal: the driver opens ``name``; the bench writes to (and may close) ``master``."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.name = os.ttyname(self.slave)

    def unplug(self) -> None:
        os.close(self.master)
        self.master = -1

    def __enter__(self) -> _Pty:
        return self

    def __exit__(self, *exc: object) -> None:
        for fd in (self.master, self.slave):
            if fd >= 0:
                os.close(fd)


def _time_to_error(unplug: bool, n: int) -> list[float]:
    """``n`` times: one frame, then silence (or the master closed); ms until the driver raises."""
    from interfaces.errors import SensorDisconnectedError, SensorTimeoutError
    from interfaces.tactile.serial_sensor import SerialTactileSensor

    expected = SensorDisconnectedError if unplug else SensorTimeoutError
    out = []
    for _ in range(n):
        with _Pty() as pty, SerialTactileSensor(pty.name, timeout_s=30.0 if unplug else 0.12) as sensor:
            os.write(pty.master, _frame())
            since = sensor.read_frame().t  # the frame's arrival, on the driver's (monotonic) clock
            if unplug:
                pty.unplug()
                since = time.monotonic()
            try:
                sensor.read_frame()
            except expected:
                out.append((time.monotonic() - since) * 1e3)
            else:
                raise RuntimeError(f"the port delivered a frame instead of {expected.__name__}")
    return out


def sensor_silence_ms(n: int) -> list[float]:
    """``n`` times: one frame, then silence; ms from its arrival stamp to the timeout error."""
    return _time_to_error(False, n)


def sensor_unplug_ms(n: int) -> list[float]:
    """``n`` times: one frame, then the pty's master closed; ms from the close to the disconnect error."""
    return _time_to_error(True, n)


class _Forward:
    """A controller asking for 0.05 m/s straight on (the architecture's ``scripted`` controller)."""

    def start(self) -> None: ...

    def stop(self) -> None: ...

    def poll(self, now: float) -> Velocity:
        return Velocity(0.05, 0.0)


def trial_loop_gaps_s(seconds: float) -> list[float]:
    """Gaps (s) between the trajectory rows of a real-time trial of ``seconds`` on the sim link."""
    import csv

    from interfaces.clock import MonotonicClock
    from interfaces.stretch import open_robot_link
    from study.bag import BagRecorder
    from study.protocol import load_protocol
    from study.storage import EventLog, TsvAppender
    from study.trial import TRAJECTORY_COLUMNS, TrialRecorder, TrialSetup, run_trial

    protocol = load_protocol(PILOT)
    clock = MonotonicClock()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rec = TrialRecorder(EventLog(folder / "e.jsonl", clock), BagRecorder(folder / "bag"),
                            TsvAppender(folder / "t.csv", TRAJECTORY_COLUMNS))
        link = open_robot_link("sim", protocol=protocol.raw, condition="joystick", clock=clock, events=rec)
        with link:
            run_trial(TrialSetup("BENCH", "joystick", _Forward(), link, clock, timeout_s=seconds), rec)
        rec.close()
        with (folder / "t.csv").open() as f:
            stamps = [float(row["t"]) for row in csv.DictReader(f)]
    return list(np.diff(stamps))


def _p99(values: list[float]) -> float:
    return float(np.percentile(values, 99))


def run(quick: bool) -> dict[str, object]:
    n = 5 if quick else 30
    silence = sensor_silence_ms(n)
    unplug = sensor_unplug_ms(n)
    seconds = 3.0 if quick else 20.0
    gaps = trial_loop_gaps_s(seconds)
    return {
        "sensor_silence_error_ms_median": round(statistics.median(silence), 1),
        "sensor_silence_error_ms_max": round(max(silence), 1),
        "sensor_unplug_error_ms_median": round(statistics.median(unplug), 2),
        "sensor_unplug_error_ms_max": round(max(unplug), 2),
        "sensor_trials": n,
        "trial_loop_seconds": seconds,
        "trial_loop_rate_hz": round(len(gaps) / sum(gaps), 2),
        "trial_loop_gap_ms_median": round(statistics.median(gaps) * 1e3, 2),
        "trial_loop_gap_ms_p99": round(_p99(gaps) * 1e3, 2),
        "trial_loop_gap_ms_max": round(max(gaps) * 1e3, 2),
    }
