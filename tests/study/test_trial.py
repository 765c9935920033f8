from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from interfaces.clock import ManualClock
from interfaces.errors import SensorDisconnectedError
from interfaces.stretch import open_robot_link
from interfaces.types import TactileFrame, Velocity
from study.bag import BagRecorder, read_bag
from study.live import ConsoleEvent, LiveSnapshot
from study.protocol import load_protocol
from study.storage import EventLog, TsvAppender, read_events
from study.trial import TRAJECTORY_COLUMNS, TrialRecorder, TrialSetup, run_trial

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


class Scripted:
    """A controller that asks for a fixed velocity (the architecture's `scripted` controller)."""

    last_raw = None  # a TactileInput without a decoder
    buffer = ()

    def __init__(self, velocity: Velocity) -> None:
        self.velocity = velocity
        self.frames: list[TactileFrame] = []
        self.started = False

    def start(self) -> None:
        self.started = True

    def poll(self, now: float) -> Velocity:
        return self.velocity if self.started else Velocity.ZERO

    def stop(self) -> None:
        self.started = False

    def feed(self, frame: TactileFrame) -> None:
        self.frames.append(frame)


class KeyConsole:
    """Console stand-in: presses keys at given trial times (the real Console is tested in tests/study/ui)."""

    def __init__(self, clock: ManualClock, presses: dict[float, tuple[str, str | None]]) -> None:
        self.clock, self.presses, self.snapshots = clock, dict(presses), []

    def update(self, snapshot: LiveSnapshot) -> list[ConsoleEvent]:
        self.snapshots.append(snapshot)
        due = [t for t in self.presses if t <= self.clock.now() + 1e-9]
        return [ConsoleEvent(*self.presses.pop(t)) for t in sorted(due)]


class UnpluggableFeed:
    def __init__(self, off: float, on: float) -> None:
        self.off, self.on, self.now, self.next = off, on, 0.0, 0.0

    def frames(self, now: float) -> list[TactileFrame]:
        self.now = now
        if self.off <= now < self.on:
            raise SensorDisconnectedError("unplugged")
        out = []
        while self.next <= now:
            out.append(TactileFrame(self.next, __import__("numpy").zeros((11, 5)), int(self.next * 50)))
            self.next += 0.02
        return out

    def reconnect(self, now: float) -> bool:
        self.now = now
        if self.now >= self.on:
            self.next = self.now
            return True
        return False

    def close(self) -> None:
        pass


def _recorder(tmp_path: Path, clock: ManualClock) -> TrialRecorder:
    return TrialRecorder(
        EventLog(tmp_path / "e.jsonl", clock), BagRecorder(tmp_path / "bag"),
        TsvAppender(tmp_path / "t.csv", TRAJECTORY_COLUMNS),
    )


def _setup(tmp_path: Path, velocity: Velocity, **kw):  # noqa: ANN003, ANN202
    protocol = load_protocol(PILOT)
    clock = ManualClock()
    rec = _recorder(tmp_path, clock)
    link = open_robot_link("sim", protocol=protocol.raw, condition="joystick", clock=clock, events=rec)
    setup = TrialSetup("P01", "joystick", Scripted(velocity), link, clock, **kw)
    return setup, rec, link, clock


def test_keys_mark_phases_and_end_the_trial(tmp_path: Path) -> None:
    setup, rec, link, clock = _setup(tmp_path, Velocity(0.05, 0.0))
    setup.console = KeyConsole(clock, {2.0: ("phase", "reached_table"), 3.0: ("phase", "picked_bottle"),
                                       4.0: ("phase", "returned")})
    out = run_trial(setup, rec)
    rec.close()
    assert out.reason == "returned" and out.duration_s == pytest.approx(4.0)
    events = read_events(tmp_path / "e.jsonl")
    phases = [(e["name"], e["source"]) for e in events if e["kind"] == "phase"]
    assert phases == [("start", "trial"), ("reached_table", "key"), ("picked_bottle", "key"), ("returned", "key")]
    assert events[-1] == {**events[-1], "kind": "trial_end", "reason": "returned"}
    rows = list(csv.DictReader((tmp_path / "t.csv").open()))
    cmd = [m for m in read_bag(tmp_path / "bag") if m.topic == "/stretch/cmd_vel"]
    assert len(rows) == len(cmd) == 81
    assert float(rows[-2]["x"]) < 6.2  # moving forward from the start (facing -x in the room)
    snap = setup.console.snapshots[-1]
    assert snap.phase == "picked_bottle" and snap.commanded.linear == pytest.approx(0.05) and snap.trail


def test_timeout(tmp_path: Path) -> None:
    setup, rec, _, _ = _setup(tmp_path, Velocity.ZERO, timeout_s=1.0)
    assert run_trial(setup, rec).reason == "timeout"
    rec.close()


def test_space_latches_estop_and_abort_ends(tmp_path: Path) -> None:
    setup, rec, link, clock = _setup(tmp_path, Velocity(0.08, 0.0))
    setup.console = KeyConsole(clock, {1.0: ("estop", None), 2.0: ("abort", None)})
    out = run_trial(setup, rec)
    rec.close()
    assert out.reason == "aborted" and link.gate.estopped
    events = read_events(tmp_path / "e.jsonl")
    assert any(e["kind"] == "safety" and e["reason"] == "estop" for e in events)
    after = [e for e in events if e["kind"] == "command" and e["t_mono"] > 1.0]
    assert after and all(e["linear"] == 0.0 for e in after)
    assert setup.console.snapshots[-1].estop


def test_sensor_unplug_stops_robot_and_trial_continues(tmp_path: Path) -> None:
    setup, rec, link, clock = _setup(tmp_path, Velocity(0.08, 0.0), timeout_s=8.0)
    setup.feed = UnpluggableFeed(off=2.0, on=4.0)
    out = run_trial(setup, rec)
    rec.close()
    assert out.reason == "timeout" and out.faults == 1
    events = read_events(tmp_path / "e.jsonl")
    faults = [(e["reason"], round(e["t_mono"], 2)) for e in events if e["kind"] == "fault"]
    assert faults[0] == ("sensor_disconnected", 2.0) and faults[1][0] == "sensor_reconnected"
    rows = list(csv.DictReader((tmp_path / "t.csv").open()))
    cmd = {round(float(r["t"]), 2): float(r["cmd_linear"]) for r in rows}
    assert cmd[1.5] > 0 and cmd[2.0] == 0.0 and cmd[3.5] == 0.0  # stopped while unplugged
    assert cmd[7.5] > 0  # moving again after the reconnect
    assert len(setup.controller.frames) > 200
    assert sum(m.topic == "/tacnav/tactile" for m in read_bag(tmp_path / "bag")) == len(setup.controller.frames)


def test_disk_full_mid_trial_stops_robot_and_keeps_whole_lines(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import errno
    import os

    from study.errors import StorageError

    setup, rec, link, clock = _setup(tmp_path, Velocity(0.08, 0.0), timeout_s=10.0)
    real_write = os.write
    calls = {"n": 0}

    def filling_write(fd: int, data: bytes) -> int:
        calls["n"] += 1
        if calls["n"] > 120:  # the disk fills up a few seconds into the trial
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", filling_write)
    with pytest.raises(StorageError, match="disk full while writing"):
        run_trial(setup, rec)
    monkeypatch.undo()
    assert link.gate.output == Velocity.ZERO  # the robot was stopped
    events = read_events(tmp_path / "e.jsonl")  # every line whole
    assert events[0]["kind"] == "trial_start"
    assert (tmp_path / "t.csv").read_text().endswith("\n")


class LateTime:
    """Stands in for ``time`` in study.trial: every sleep oversleeps 30 ms, like a loaded machine."""

    def __init__(self, oversleep_s: float = 0.03) -> None:
        self.t, self.oversleep_s, self.sleeps = 1000.0, oversleep_s, 0

    def monotonic(self) -> float:
        return self.t

    def now(self) -> float:  # also the trial's clock
        return self.t

    def sleep(self, seconds: float) -> None:
        self.sleeps += 1
        self.t += seconds + self.oversleep_s


def test_real_time_loop_keeps_its_20_hz_grid_when_wake_ups_are_late(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import study.trial
    from study.trial import open_trajectory

    late = LateTime()
    monkeypatch.setattr(study.trial, "time", late)  # injected clock and sleep: nothing here waits
    protocol = load_protocol(PILOT)
    rec = TrialRecorder(EventLog(tmp_path / "e.jsonl", late), BagRecorder(tmp_path / "bag"),
                        open_trajectory(tmp_path / "t.csv"))
    link = open_robot_link("sim", protocol=protocol.raw, condition="joystick", clock=late, events=rec)
    out = run_trial(TrialSetup("P01", "joystick", Scripted(Velocity(0.05, 0.0)), link, late, timeout_s=3.0), rec)
    rec.close()
    assert out.reason == "timeout"
    stamps = [float(r["t"]) - 1000.0 for r in csv.DictReader((tmp_path / "t.csv").open())]
    slots = [math.floor(t / 0.05 + 1e-9) for t in stamps]
    # One row per 50 ms slot of the grid from the start, every slot after the first used: 20 Hz on
    # average although every wake-up is 30 ms late (a relative sleep would give 1 / 80 ms = 12.5 Hz).
    assert slots == list(range(len(slots))) and len(slots) == 61


def test_one_time_base_for_trajectory_events_and_bag_at_any_uptime(tmp_path: Path) -> None:
    """A day of uptime: ``t`` keeps every 20 Hz tick apart (``%.6g`` gave four rows one stamp), and
    ``t_wall``, the events' ``t_wall`` and the bag's log times all come from the trial's one offset."""
    from datetime import datetime, timezone

    from study.trial import open_trajectory

    protocol = load_protocol(PILOT)
    clock = ManualClock(86_400.0 + 1234.5678)
    rec = TrialRecorder(EventLog(tmp_path / "e.jsonl", clock), BagRecorder(tmp_path / "bag"),
                        open_trajectory(tmp_path / "t.csv"))
    link = open_robot_link("sim", protocol=protocol.raw, condition="joystick", clock=clock, events=rec)
    run_trial(TrialSetup("P01", "joystick", Scripted(Velocity(0.05, 0.0)), link, clock, timeout_s=1.0), rec)
    rec.close()
    events = read_events(tmp_path / "e.jsonl")
    start = events[0]
    assert start["kind"] == "trial_start" and start["clock"] == "simulated"
    offset = start["clock_offset_ns"]
    rows = list(csv.DictReader((tmp_path / "t.csv").open()))
    t = [float(r["t"]) for r in rows]
    assert len(set(t)) == len(t) == 21 and t[1] - t[0] == pytest.approx(0.05, abs=1e-9)
    for r in rows:
        assert r["t_wall"] == f"{(round(float(r['t']) * 1e9) + offset) / 1e9:.6f}"
    for e in events:  # to the microsecond, by integers: ISO time of round(t_mono * 1e9) + offset
        ns = round(e["t_mono"] * 1e9) + offset
        wall = datetime.fromtimestamp(ns // 10**9, timezone.utc).replace(microsecond=ns % 10**9 // 1000)
        assert e["t_wall"] == wall.isoformat(timespec="microseconds").replace("+00:00", "Z")
    cmd = [m.log_time for m in read_bag(tmp_path / "bag") if m.topic == "/stretch/cmd_vel"]
    assert [(ns - offset) / 1e9 for ns in cmd] == pytest.approx(t, abs=1e-9)
