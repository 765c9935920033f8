"""LabStreamingLayer: a trial's four outlets, read by a pylsl inlet in a second process.

liblsl runs with the project's ``interfaces/lsl_api.cfg`` (127.0.0.1 only),
set as ``LSLAPICFG`` by tests/conftest.py before any outlet exists; the reader
inherits it. The trial is a real :func:`study.trial.run_trial` on the ``sim``
link, recorded through :class:`study.trial.TrialRecorder` (event log, bag,
trajectory), which feeds the outlets.
"""

from __future__ import annotations

import csv
import json
import os
import selectors
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from interfaces.clock import ManualClock
from interfaces.lsl import LOOPBACK_CONFIG, MARKER_KINDS, STREAMS, LslOutlets
from interfaces.stretch import open_robot_link
from interfaces.types import TactileFrame, Velocity
from study.bag import BagRecorder, read_bag
from study.lsl import lsl_streams
from study.protocol import DEFAULT_PROTOCOL, load_protocol
from study.storage import EventLog, TsvAppender, read_events
from study.trial import TRAJECTORY_COLUMNS, TrialRecorder, TrialSetup, run_trial

READER = r"""
import json, sys, threading, time
import pylsl

prefix = sys.argv[1]
names = ["TacNav-Markers", "TacNav-Tactile", "TacNav-Command", "TacNav-Odometry"]
inlets = {}
for name in names:
    source_id = prefix + "/" + name.removeprefix("TacNav-").lower()
    found = pylsl.resolve_byprop("source_id", source_id, 1, 30.0)
    if not found:
        print(json.dumps({"error": "not found: " + source_id}), flush=True)
        sys.exit(1)
    inlet = pylsl.StreamInlet(found[0], max_buflen=360, recover=False)
    inlet.open_stream(timeout=30.0)
    inlets[name] = inlet
print("ready", flush=True)
out = {}
for name, inlet in inlets.items():
    info = inlet.info(timeout=30.0)
    desc = info.desc()
    out[name] = {
        "type": info.type(), "channel_count": info.channel_count(), "nominal_srate": info.nominal_srate(),
        "source_id": info.source_id(), "labels": info.get_channel_labels(), "units": info.get_channel_units(),
        "participant": desc.child_value("participant"), "condition": desc.child_value("condition"),
        "simulated": desc.child_value("simulated"), "samples": [], "stamps": [],
    }
expected = {}
threading.Thread(target=lambda: expected.update(json.loads(sys.stdin.readline())), daemon=True).start()
deadline = time.monotonic() + 120.0  # bound only: it stops as soon as it has what the writer wrote
while time.monotonic() < deadline:
    for name, inlet in inlets.items():
        samples, stamps = inlet.pull_chunk(timeout=0.05)
        out[name]["samples"] += samples
        out[name]["stamps"] += stamps
    if expected and all(len(out[n]["samples"]) >= expected[n] for n in names):
        break
print(json.dumps({"streams": out, "expected": expected}), flush=True)
"""


class Script:
    """A controller asking for a fixed velocity, taking tactile frames (the `scripted` controller)."""

    last_raw = None  # a TactileInput without a decoder
    buffer = ()

    def __init__(self, velocity: Velocity) -> None:
        self.velocity, self.running, self.frames = velocity, False, 0

    def start(self) -> None:
        self.running = True

    def poll(self, now: float) -> Velocity:
        return self.velocity if self.running else Velocity.ZERO

    def stop(self) -> None:
        self.running = False

    def feed(self, frame: TactileFrame) -> None:
        self.frames += 1


class Frames:
    """A 50 Hz tactile feed whose frame k holds k + taxel index (row * 5 + col)."""

    def __init__(self) -> None:
        self.next, self.k = 0.0, 0

    def frames(self, now: float) -> list[TactileFrame]:
        out = []
        while self.next <= now + 1e-9:
            out.append(TactileFrame(self.next, self.k + np.arange(55.0).reshape(11, 5), self.k))
            self.next, self.k = self.next + 0.02, self.k + 1
        return out

    def reconnect(self, now: float) -> bool:
        return True

    def close(self) -> None:
        pass


def _start_reader(prefix: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-c", READER, prefix], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ))  # LSLAPICFG from conftest


def _wait_ready(reader: subprocess.Popen[str]) -> None:
    assert reader.stdout is not None
    with selectors.DefaultSelector() as sel:
        sel.register(reader.stdout, selectors.EVENT_READ)
        if not sel.select(60.0):
            reader.kill()
            pytest.fail("the LSL reader did not connect within 60 s")
    line = reader.stdout.readline()
    if line.strip() != "ready":
        reader.kill()
        pytest.fail(f"the LSL reader failed: {line!r} {reader.stderr.read() if reader.stderr else ''}")


def test_config_confines_liblsl_to_loopback() -> None:
    assert os.environ["LSLAPICFG"] == str(LOOPBACK_CONFIG)
    settings = {}
    for line in LOOPBACK_CONFIG.read_text().splitlines():
        if "=" in line and not line.startswith(";"):
            key, value = (part.strip() for part in line.split("=", 1))
            settings[key] = value
    assert settings["ResolveScope"] == "machine" and settings["IPv6"] == "disable"
    for key in ("MachineAddresses", "AddressesOverride", "Interfaces", "KnownPeers"):
        assert settings[key] == "{127.0.0.1}", key
    assert settings["ListenAddress"] == "127.0.0.1" and settings["TTLOverride"] == "0"


def test_four_streams_reach_a_second_process(tmp_path: Path) -> None:
    protocol = load_protocol(DEFAULT_PROTOCOL)
    pid = f"L{os.getpid() % 100000}"
    clock = ManualClock()
    rec = TrialRecorder(EventLog(tmp_path / "e.jsonl", clock), BagRecorder(tmp_path / "bag"),
                        TsvAppender(tmp_path / "t.csv", TRAJECTORY_COLUMNS))
    outlets = lsl_streams(protocol, simulated=True)(pid, "tactile", clock)
    assert isinstance(outlets, LslOutlets)
    rec.attach(outlets)
    reader = _start_reader(f"tacnav/{protocol.study.name}/sub-{pid}/tactile")
    try:
        _wait_ready(reader)
        link = open_robot_link("sim", protocol=protocol.raw, condition="tactile", clock=clock, events=rec)
        controller = Script(Velocity(0.1, 0.05))
        setup = TrialSetup(pid, "tactile", controller, link, clock, timeout_s=3.0, feed=Frames(), simulated=True,
                           rate_hz=protocol.study.control_rate_hz)
        with link:
            outcome = run_trial(setup, rec)
        rec.close()  # the outlets fall silent but stay open: nothing queued is lost
        events = read_events(tmp_path / "e.jsonl")
        pushed = {  # what the recorder wrote, from its own files
            "TacNav-Markers": sum(e["kind"] in MARKER_KINDS for e in events),
            "TacNav-Tactile": controller.frames,
            "TacNav-Command": sum(1 for m in read_bag(tmp_path / "bag") if m.topic == "/stretch/cmd_vel"),
            "TacNav-Odometry": sum(1 for m in read_bag(tmp_path / "bag") if m.topic == "/odom"),
        }
        stdout, stderr = reader.communicate(json.dumps(pushed) + "\n", timeout=180)
    finally:
        if reader.poll() is None:
            reader.kill()
            reader.communicate()
        outlets.release()
    assert outcome.reason == "timeout"
    result: dict[str, Any] = json.loads(stdout.strip().splitlines()[-1])
    streams = result["streams"]
    assert {name: len(s["samples"]) for name, s in streams.items()} == pushed, stderr[-2000:]
    assert list(streams) == list(STREAMS)
    shape = {name: (s["type"], s["channel_count"], s["nominal_srate"]) for name, s in streams.items()}
    assert shape == {"TacNav-Markers": ("Markers", 1, 0.0), "TacNav-Tactile": ("Tactile", 55, 50.0),
                     "TacNav-Command": ("Control", 2, 20.0), "TacNav-Odometry": ("Mocap", 5, 30.0)}
    for s in streams.values():
        assert s["source_id"].startswith(f"tacnav/tacnav-pilot/sub-{pid}/tactile/")
        assert (s["participant"], s["condition"], s["simulated"]) == (f"sub-{pid}", "tactile", "true")
    tactile = streams["TacNav-Tactile"]
    assert tactile["labels"] == [f"r{r}c{c}" for r in range(11) for c in range(5)]
    assert streams["TacNav-Command"]["labels"] == ["linear", "angular"]
    assert streams["TacNav-Command"]["units"] == ["m/s", "rad/s"]
    assert streams["TacNav-Odometry"]["units"] == ["m", "m", "rad", "m/s", "rad/s"]

    # every sample the recorder wrote, in order, on the trial clock plus the recorded offset
    (clock_event,) = [e for e in events if e["kind"] == "lsl_clock"]
    offset = clock_event["lsl_minus_trial_s"]
    with (tmp_path / "t.csv").open() as f:
        rows = list(csv.DictReader(f))
    command = streams["TacNav-Command"]
    assert len(command["samples"]) == len(rows) >= 60  # one per 20 Hz tick of the 3 s trial
    assert np.allclose(command["samples"], [[float(r["cmd_linear"]), float(r["cmd_angular"])] for r in rows],
                       atol=1e-6)
    assert np.allclose(np.array(command["stamps"]) - offset, [float(r["t"]) for r in rows], atol=1e-6)
    assert tactile["samples"][7][12] == 7 + 12  # frame 7, taxel r2c2 (row-major)
    assert pushed["TacNav-Odometry"] > 50 and pushed["TacNav-Tactile"] > 100
    markers = [json.loads(m[0]) for m in streams["TacNav-Markers"]["samples"]]
    kinds = [m["kind"] for m in markers]
    assert kinds[:3] == ["trial_start", "lsl_clock", "phase"] and markers[2]["name"] == "start"
    assert markers[1]["lsl_minus_trial_s"] == pytest.approx(offset)
    assert kinds[-1] == "trial_end" and markers[-1]["reason"] == "timeout"
    assert "command" not in kinds  # commands are their own stream
