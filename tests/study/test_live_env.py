"""The live environment's trial wiring, headless: sim robot, a virtual joystick, the real console, posted keys."""

from __future__ import annotations

from pathlib import Path

import pytest

from study.bag import BagRecorder
from study.calibration import CalibrationResult
from study.live_env import LiveEnvironment, _CaptureSources
from study.protocol import load_protocol
from study.storage import EventLog, TsvAppender, read_events
from study.trial import TRAJECTORY_COLUMNS, TrialRecorder, TrialSetup, open_trajectory, run_trial

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


def _calibration(model: object = None, paths: dict[str, Path] | None = None) -> CalibrationResult:
    """A calibration with no windows: the trial reads only its model, report and paths."""
    import numpy as np

    return CalibrationResult(np.empty((0, 55), np.float32), np.empty(0, np.int64), np.empty(0), model, {},
                             paths or {})


def test_console_keys_drive_a_live_joystick_trial(tmp_path: Path) -> None:
    pygame = pytest.importorskip("pygame")
    from interfaces.sdl_virtual import VirtualJoystick

    protocol = load_protocol(PILOT)
    env = LiveEnvironment(protocol, robot="sim", sensor="sim")
    with VirtualJoystick(n_axes=2) as stick:
        stick.set_axis(1, -1.0)  # pushed forward
        log = EventLog(tmp_path / "e.jsonl", env.session_clock())
        rec = TrialRecorder(log, BagRecorder(tmp_path / "bag"), TsvAppender(tmp_path / "t.csv", TRAJECTORY_COLUMNS))
        clock = env.trial_clock()
        parts = env.trial("joystick", clock, rec, _calibration())
        parts.console.open()
        for key in (pygame.K_SPACE, pygame.K_t, pygame.K_b, pygame.K_r):
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=0, unicode=""))
        setup = TrialSetup("P01", "joystick", parts.controller, parts.link, clock,
                           room=None, console=parts.console, timeout_s=5.0)
        with parts.link:
            out = run_trial(setup, rec)
        parts.console.save_screenshot(tmp_path / "console.png")
        parts.cleanup()
        rec.close()
    assert out.reason == "returned"
    events = read_events(tmp_path / "e.jsonl")
    assert [e["name"] for e in events if e["kind"] == "phase"] == [
        "start",
        "reached_table",
        "picked_bottle",
        "returned",
    ]
    assert any(e["kind"] == "safety" and e["reason"] == "estop" for e in events)
    assert [e["axes"] for e in events if e["kind"] == "input"][0] == [-1.0, 0.0]  # the stick, read with a window open
    assert (tmp_path / "console.png").stat().st_size > 1000


def test_live_trial_over_dds_against_fake_stretch(tmp_path: Path, fake_stretch, dds_domain: int) -> None:  # noqa: ANN001
    """Real DDS traffic on loopback: `tacnav fake-stretch` in a subprocess, the live env's dds link."""
    from interfaces.sdl_virtual import VirtualJoystick

    fake_stretch("--mode", "navigation", timeout=30.0)
    protocol = load_protocol(PILOT)
    env = LiveEnvironment(protocol, robot="dds", sensor="sim", domain=dds_domain)
    with VirtualJoystick(n_axes=2) as stick:
        stick.set_axis(1, -1.0)  # forward, 0.1 m/s
        rec = TrialRecorder(EventLog(tmp_path / "e.jsonl", env.session_clock()), BagRecorder(tmp_path / "bag"),
                            open_trajectory(tmp_path / "t.csv"))  # t at full precision
        clock = env.trial_clock()
        parts = env.trial("joystick", clock, rec, _calibration())
        setup = TrialSetup("P01", "joystick", parts.controller, parts.link, clock,
                           room=None, console=None, timeout_s=3.0)
        with parts.link:
            out = run_trial(setup, rec)
        parts.cleanup()
        rec.close()
    assert out.reason == "timeout"
    import csv

    rows = list(csv.DictReader((tmp_path / "t.csv").open()))
    # From the rows' own stamps (the trial clock), not from how long this machine took: at most one
    # row per 50 ms slot of the 20 Hz grid from the trial's start, until the 3 s timeout. A loaded
    # machine may skip slots (fewer rows), so the count has no lower bound.
    events = read_events(tmp_path / "e.jsonl")
    (start,) = [e["t_mono"] for e in events if e["kind"] == "trial_start"]
    stamps = [float(r["t"]) for r in rows]
    slots = [int((t - start + 1e-4) / 0.05) for t in stamps]  # trial_start is logged microseconds after t0
    assert len(rows) >= 2 and all(b > a for a, b in zip(slots, slots[1:], strict=False)), slots
    assert stamps[-1] - start >= 3.0 - 1e-4
    assert rows[-1]["cmd_linear"] == "0.1"  # the stick forward, through the gate's ramp to the joystick's cap
    assert [e["axes"] for e in events if e["kind"] == "input"][-1] == [-1.0, 0.0], events
    moved = [float(r["x"]) for r in rows if r["x"]]
    assert moved and moved[-1] > 0.1, events  # odometry from the other process: it drove forward
    from rosbags.typesys import Stores, get_typestore

    from study.bag import read_bag

    ts = get_typestore(Stores.ROS2_HUMBLE)
    seen = {m.topic: ts.deserialize_cdr(m.data, m.msgtype).data for m in read_bag(tmp_path / "bag")
            if m.topic in ("/mode", "/is_runstopped")}
    assert seen == {"/mode": "navigation", "/is_runstopped": False}  # the driver's state, as the link saw it


def test_voice_trial_enrols_the_participant_once_and_reuses_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The microphone is the one stand-in (no sound card here): it plays WAV fixtures, first a failed take."""
    import contextlib
    import csv

    import speech_recognition as sr

    import interfaces.voice
    from interfaces.events import EventRecorder

    fixtures = PILOT.parents[1] / "tests" / "fixtures" / "voice"
    with (fixtures / "enrolment" / "manifest.csv").open(newline="") as f:
        takes = [fixtures / "enrolment" / r["file"] for r in csv.DictReader(f) if r["voice"] == "en-029+m4"]
    failed = [fixtures / "oog_hello_there_en-us.wav"] * 8  # heard as no command: the enrolment must be redone
    played = iter(failed + takes)

    def capture() -> sr.AudioData:
        with sr.AudioFile(str(next(played))) as source:
            return sr.Recognizer().record(source)

    monkeypatch.setattr(interfaces.voice, "microphone_capture", lambda config: contextlib.nullcontext(capture))
    asked: list[str] = []
    env = LiveEnvironment(load_protocol(PILOT), robot="sim", sensor="sim", ask=lambda q: asked.append(q) or "")
    saved = tmp_path / "calib" / "voice-enrolment.json"
    saved.parent.mkdir()
    sink = EventRecorder()
    parts = env.trial("voice", env.trial_clock(), sink, _calibration(paths={"voice_enrolment": saved}))
    parts.cleanup()
    enrolment = parts.controller.enrolment  # fitted on the takes, with the model adapted to them
    assert enrolment is not None and enrolment.mllr is not None and enrolment.min_confidence_move < -27.5
    assert saved.exists() and next(played, None) is None
    assert sum("Voice enrolment" in q for q in asked) == 16 and sum("redo" in q for q in asked) == 1
    kinds = [e[0] for e in sink.events]
    assert kinds.count("fault") == 1 and kinds.count("voice_enrolment") == 1

    asked.clear()
    again = env.trial("voice", env.trial_clock(), EventRecorder(), _calibration(paths={"voice_enrolment": saved}))
    again.cleanup()
    assert asked == [] and again.controller.enrolment == parts.controller.enrolment


def test_the_live_environment_marks_what_is_simulated() -> None:
    protocol = load_protocol(PILOT)
    real = LiveEnvironment(protocol, robot="dds", sensor="/dev/ttyACM0")
    assert (real.simulated, real.dry_run, real.simulated_components) == (False, False, ())
    calibration_only = LiveEnvironment(protocol, robot=None, sensor="/dev/ttyACM0")
    assert not calibration_only.simulated
    assert LiveEnvironment(protocol, robot="sim", sensor="/dev/ttyACM0").simulated_components == ("robot",)
    dry = LiveEnvironment(protocol, robot="dds", sensor="socket://127.0.0.1:7000", dry_run=True)
    assert dry.simulated and dry.simulated_components == ()


def _tactile_calibration(tmp_path: Path, participant: int) -> CalibrationResult:
    """A calibration as a session saves it: the participant's CK-SVM, and the tare beside the report."""
    import io

    import numpy as np

    from interfaces.tactile import grip_dataset, make_intent_classifier
    from interfaces.tactile.sim_source import sim_tare

    X, y = grip_dataset(participant)
    model = make_intent_classifier("ck-svm", random_state=0).fit(X, y)
    report = tmp_path / "calib" / "sub-P01_calib-report.json"
    report.parent.mkdir()
    tare = sim_tare()  # what the fake skin's counts need: 200 + 1000 * pressure
    buf = io.BytesIO()
    np.savez(buf, baseline=tare.baseline, scale=tare.scale)
    (report.parent / "sub-P01_calib-tare.npz").write_bytes(buf.getvalue())
    return _calibration(model, {"report": report})


def test_threaded_feed_through_a_pty_stops_the_robot_on_an_unplug_and_resumes(
    tmp_path: Path, fake_skin  # noqa: ANN001
) -> None:
    """The session's own tactile feed (ThreadedFeed, serial driver, tare) against `tacnav fake-skin` on a pty."""
    import csv
    import re

    calibration = _tactile_calibration(tmp_path, participant=2)
    script = tmp_path / "hand.txt"
    script.write_text("0 neutral\n1 speed_up\n")
    # Seed 2: a hand placement this CK-SVM reads right for every intent (not all placements are: its
    # per-placement accuracy is about 0.9 on simulated participant 2; the classifier is not what is tested here).
    skin = fake_skin("--participant", "2", "--seed", "2", "--script", str(script), "--link", str(tmp_path / "skin"),
                     "--unplug-after", "7", "--unplug-for", "1.5")
    env = LiveEnvironment(load_protocol(PILOT), robot="sim", sensor=skin.url)
    rec = TrialRecorder(EventLog(tmp_path / "e.jsonl", env.session_clock()), BagRecorder(tmp_path / "bag"),
                        TsvAppender(tmp_path / "t.csv", TRAJECTORY_COLUMNS))
    clock = env.trial_clock()
    parts = env.trial("tactile", clock, rec, calibration)
    setup = TrialSetup("P01", "tactile", parts.controller, parts.link, clock, room=None, console=None,
                       timeout_s=12.0, feed=parts.feed)
    try:
        with parts.link:
            out = run_trial(setup, rec)
    finally:
        parts.cleanup()
        rec.close()
    assert out.reason == "timeout" and out.faults == 1
    printed = [skin.next_line() for _ in range(3)]
    unplugged = next(line for line in printed if "unplugged" in line)
    t_unplug = float(re.search(r"\[t_mono ([\d.]+)\]", unplugged).group(1))  # type: ignore[union-attr]
    events = read_events(tmp_path / "e.jsonl")
    [lost] = [e for e in events if e["kind"] == "fault" and e["reason"] == "sensor_disconnected"]
    [back] = [e for e in events if e["kind"] == "fault" and e["reason"] == "sensor_reconnected"]
    assert skin.url in lost["detail"] and t_unplug <= lost["t_mono"] < back["t_mono"]
    commands = [e for e in events if e["kind"] == "command"]
    before = [c for c in commands if c["t_mono"] < t_unplug]
    assert before and before[-1]["linear"] > 0.05, before  # it was moving when the cable was pulled
    zero = next(c for c in commands if c["t_mono"] >= t_unplug)
    assert zero["linear"] == 0.0 and zero["angular"] == 0.0
    assert zero["t_mono"] - t_unplug <= 0.5  # stopped within half a second, on the log's clock
    rows = list(csv.DictReader((tmp_path / "t.csv").open()))
    away = [r for r in rows if zero["t_mono"] <= float(r["t"]) <= back["t_mono"]]
    assert away and all(float(r["cmd_linear"]) == 0.0 and float(r["cmd_angular"]) == 0.0 for r in away)
    intents = [e for e in events if e["kind"] == "intent" and e["t_mono"] > back["t_mono"]]
    assert intents  # frames flow again after the re-plug: the decoder runs on fresh windows


def test_threaded_feed_reports_a_reader_bug_as_a_sensor_fault(caplog: pytest.LogCaptureFixture) -> None:
    """An unexpected error in the reader thread is logged with its traceback and stops the robot like an unplug."""
    import threading

    from interfaces.errors import SensorError
    from interfaces.types import TactileFrame
    from study.live_env import ThreadedFeed

    done = threading.Event()

    class Broken:
        def __iter__(self):  # noqa: ANN204
            import numpy as np

            yield TactileFrame(1.0, np.zeros((11, 5)), 0)
            done.set()
            raise ValueError("decoder bug")

        def close(self) -> None:
            pass

    with caplog.at_level("ERROR"):
        feed = ThreadedFeed(Broken)
        assert done.wait(10.0)
        feed._thread.join(timeout=10.0)  # type: ignore[union-attr]
    assert len(feed.frames(0.0)) == 1  # the frame that came before the failure is handed out first
    with pytest.raises(SensorError, match=r"tactile reader failed: ValueError: decoder bug"):
        feed.frames(0.0)
    assert any("tactile reader thread failed" in r.message and r.exc_info for r in caplog.records)
    feed.close()


def test_a_calibration_redo_releases_the_first_captures_sensor_port() -> None:
    """Each capture (the first, then a redo) opens the sensor; the earlier port is closed before the next opens."""
    import os
    import tty

    from interfaces.tactile.serial_sensor import SerialTactileSensor

    master, slave = os.openpty()
    tty.setraw(slave)
    opened: list[SerialTactileSensor] = []

    def open_sensor(intents: object) -> SerialTactileSensor:
        opened.append(SerialTactileSensor(os.ttyname(slave)))
        return opened[-1]

    sources = _CaptureSources(open_sensor)
    try:
        sources(None)
        sources(None)  # the redo of one intent
        assert [sensor._port.is_open for sensor in opened] == [False, True]
        sources.close()
        assert not opened[1]._port.is_open
    finally:
        for sensor in opened:
            sensor.close()
        os.close(master)
        os.close(slave)


def test_a_trial_whose_controller_cannot_be_built_closes_its_link(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A tactile trial with a corrupt tare file: the error propagates, the link opened for it stops and closes."""
    from interfaces.events import EventRecorder
    from study.errors import CalibrationError

    calib = tmp_path / "calib"
    calib.mkdir()
    (calib / "sub-P01_tare.npz").write_bytes(b"not a numpy archive")
    env = LiveEnvironment(load_protocol(PILOT), robot="sim", sensor="/dev/tacnav-no-such-port")
    opened = []
    open_link = env._open_link

    def spy(condition: str, sink: object) -> object:
        opened.append(open_link(condition, sink))  # the real simulated link, recorded
        return opened[-1]

    monkeypatch.setattr(env, "_open_link", spy)
    calibration = _calibration(paths={"report": calib / "sub-P01_report.json"})
    unreadable = r"tare file .*sub-P01_tare\.npz cannot be read as a tare .*expected the \.npz"
    with pytest.raises(CalibrationError, match=unreadable):
        env.trial("tactile", env.trial_clock(), EventRecorder(), calibration)
    assert len(opened) == 1
    link = opened[0]
    assert link.gate.closed and link.output.linear == 0.0 and link.output.angular == 0.0
