"""The runstop pressed mid-trial over real DDS (`tacnav fake-stretch` in a subprocess): the gate latches,
the base stops, the event is logged, releasing does not restart motion; the console's e-stop presses the
robot's /runstop too and logs whether it worked."""

from __future__ import annotations

import csv
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

pytest.importorskip("cyclonedds", reason="the dds link needs cyclonedds")

from interfaces.clock import MonotonicClock  # noqa: E402
from interfaces.stretch import open_robot_link  # noqa: E402
from interfaces.types import Velocity  # noqa: E402
from study.bag import BagRecorder  # noqa: E402
from study.live import ConsoleEvent  # noqa: E402
from study.protocol import load_protocol  # noqa: E402
from study.storage import EventLog, read_events  # noqa: E402
from study.trial import TrialRecorder, TrialSetup, open_trajectory, run_trial  # noqa: E402

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


class Forward:
    """The scripted controller: always asks for 0.1 m/s forward."""

    def start(self) -> None: ...

    def stop(self) -> None: ...

    def poll(self, now: float) -> Velocity:
        return Velocity(0.1, 0.0)


class EstopAt:
    """The console's SPACE at ``t`` s of the trial (the real console is tested in tests/study/ui)."""

    def __init__(self, clock: MonotonicClock, t: float) -> None:
        self.clock, self.at, self.t0 = clock, t, clock.now()

    def update(self, snapshot):  # noqa: ANN001, ANN201
        if self.at is not None and snapshot.elapsed_s >= self.at:
            self.at = None
            return [ConsoleEvent("estop", None, "space")]
        return []


def until(predicate: Callable[[], bool], timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    tick = threading.Event()
    while not predicate():
        if time.monotonic() > deadline:
            return False
        tick.wait(0.02)
    return True


def _trial(tmp_path: Path, domain: int, console=None, timeout_s: float = 6.0):  # noqa: ANN001, ANN202
    protocol = load_protocol(PILOT)
    clock = MonotonicClock()
    rec = TrialRecorder(EventLog(tmp_path / "e.jsonl", clock), BagRecorder(tmp_path / "bag"),
                        open_trajectory(tmp_path / "t.csv"))
    link = open_robot_link("dds", protocol=protocol.raw, condition="joystick", clock=clock, events=rec, domain=domain)
    setup = TrialSetup("P01", "joystick", Forward(), link, clock, timeout_s=timeout_s,
                       console=console(clock) if console else None)
    return setup, rec, link


def test_a_runstop_pressed_mid_trial_latches_and_its_release_does_not_restart(
    tmp_path: Path, fake_stretch, dds_domain: int  # noqa: ANN001
) -> None:
    from cyclonedds.domain import DomainParticipant

    from interfaces.stretch.dds_service import SetBoolClient

    fake_stretch("--mode", "navigation")
    operator = SetBoolClient(DomainParticipant(dds_domain), "/runstop")
    setup, rec, link = _trial(tmp_path, dds_domain)
    marks: dict[str, float] = {}

    def press_and_release() -> None:
        moving = lambda: (o := link.latest_odometry()) is not None and o.linear > 0.08  # noqa: E731
        if until(moving):
            marks["press"] = time.monotonic()
            operator.call(5.0, data=True)
            if until(lambda: link.latest_odometry().linear == 0.0):
                marks["stopped"] = time.monotonic()
                operator.call(5.0, data=False)
                until(lambda: link.runstopped is False)
                marks["release"] = time.monotonic()

    presser = threading.Thread(target=press_and_release, daemon=True)
    presser.start()
    with link:
        outcome = run_trial(setup, rec)
    presser.join(timeout=20)
    rec.close()
    assert set(marks) == {"press", "stopped", "release"}, marks
    assert outcome.reason == "timeout"
    events = read_events(tmp_path / "e.jsonl")
    safety = [(e["reason"], e.get("detail"), e["t_mono"]) for e in events if e["kind"] == "safety"]
    pressed = next(t for r, d, t in safety if (r, d) == ("estop", "runstop"))  # the event is logged
    released = next(t for r, _, t in safety if r == "runstop_released")
    assert marks["press"] <= pressed <= released
    rows = [r for r in csv.DictReader((tmp_path / "t.csv").open()) if r["linear"]]
    after_press = [r for r in rows if float(r["t"]) > pressed + 0.05]
    assert after_press and all(float(r["cmd_linear"]) == 0.0 for r in after_press)  # the gate latched
    after_release = [r for r in rows if float(r["t"]) > released + 0.1]
    assert len(after_release) >= 10  # a second and more of the trial after the release ...
    assert all(float(r["linear"]) == 0.0 for r in after_release)  # ... and the base never moved again
    assert link.gate.estopped


def test_the_console_estop_presses_the_robots_runstop(tmp_path: Path, fake_stretch, dds_domain: int) -> None:  # noqa: ANN001
    fake_stretch("--mode", "navigation")
    setup, rec, link = _trial(tmp_path, dds_domain, console=lambda clock: EstopAt(clock, 1.0), timeout_s=3.0)
    with link:
        run_trial(setup, rec)
        assert until(lambda: link.runstopped is True)  # the robot itself is runstopped now
    rec.close()
    events = read_events(tmp_path / "e.jsonl")
    asked = [e for e in events if e["kind"] == "safety" and e["reason"] == "runstop_requested"]
    assert [(e["success"], e["detail"]) for e in asked] == [(True, "is_runstopped: True")]
    assert events.index(asked[0]) < [e["kind"] for e in events].index("trial_end")


def test_the_console_estop_logs_a_runstop_that_failed(tmp_path: Path, dds_domain: int) -> None:
    """No robot on the domain: the gate still latches; the /runstop call fails and the log says so."""
    from interfaces.stretch.dds import DdsLink
    from interfaces.stretch.safety import SafetyLimits

    clock = MonotonicClock()
    rec = TrialRecorder(EventLog(tmp_path / "e.jsonl", clock), BagRecorder(tmp_path / "bag"),
                        open_trajectory(tmp_path / "t.csv"))
    link = DdsLink(SafetyLimits(0.1, 0.5), domain=dds_domain, clock=clock, events=rec, switch_to_navigation=False,
                   wait=False, startup_s=30.0)
    with link:
        setup = TrialSetup("P01", "joystick", Forward(), link, clock, timeout_s=1.5, console=EstopAt(clock, 0.2))
        run_trial(setup, rec)
    rec.close()
    events = read_events(tmp_path / "e.jsonl")
    asked = [e for e in events if e["kind"] == "safety" and e["reason"] == "runstop_requested"]
    assert [e["success"] for e in asked] == [False] and "no server for service '/runstop'" in asked[0]["detail"]
    assert link.gate.estopped
