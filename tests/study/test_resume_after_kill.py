"""A session process killed with SIGKILL mid-condition resumes to completion; earlier data is untouched."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from study.bag import is_complete, read_bag
from study.storage import read_events

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


def small_protocol(tmp_path: Path, conditions: str | None = None) -> Path:
    """The pilot protocol with a short calibration and a 20 s trial timeout (a test budget)."""
    text = PILOT.read_text()
    text = text.replace("samples_per_intent = 40", "samples_per_intent = 10")
    text = text.replace("timeout_s = 300.0", "timeout_s = 20.0")
    if conditions is not None:
        text = text.replace('conditions = ["voice", "joystick", "tactile"]', conditions)
    out = tmp_path / "pilot-small.toml"
    out.write_text(text)
    return out


def _digests(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _session_cmd(protocol: Path, out: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "study.cli", "session", "--protocol", str(protocol), "--participant", "P01",
        "--robot", "sim", "--sensor", "sim", "--simulate-participant", "--out", str(out), *extra,
    ]


def _wait_for(predicate, timeout_s: float, what: str) -> None:  # noqa: ANN001
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.05)


def test_kill9_mid_condition_then_resume(tmp_path: Path) -> None:
    protocol = small_protocol(tmp_path)
    out = tmp_path / "study"
    proc = subprocess.Popen(_session_cmd(protocol, out, "--pace", "4"), stdout=subprocess.PIPE, text=True,
                            cwd=tmp_path)
    assert proc.stdout is not None
    order = None
    try:
        for line in proc.stdout:
            if line.startswith("participant P01: order "):
                order = line.split("order ", 1)[1].split(" (")[0].split(", ")
            if order and line.strip() == f"stage: running {order[1]}":
                break
        else:
            pytest.fail(f"session ended before the second condition (exit {proc.wait()})")
        second = out / "sub-P01" / f"cond-{order[1]}"
        events = second / f"sub-P01_cond-{order[1]}_events.jsonl"

        def past_first_flush() -> bool:  # the trial loop flushes the bag every 5 s of trial time
            return events.exists() and any(
                e["kind"] == "command" and e["t_mono"] > 6.0 for e in read_events(events)
            )

        _wait_for(past_first_flush, 60, "the second condition to be under way")
        before = {
            "calib": _digests(out / "sub-P01" / "calib"),
            "first": _digests(out / "sub-P01" / f"cond-{order[0]}"),
            "participants": hashlib.sha256((out / "participants.tsv").read_bytes()).hexdigest(),
        }
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    session = json.loads((out / "sub-P01" / "session.json").read_text())
    assert session["state"] == "running" and session["current"] == order[1]

    done = subprocess.run(_session_cmd(protocol, out, "--pace", "0", "--resume"), capture_output=True, text=True,
                          cwd=tmp_path, timeout=240)
    assert done.returncode == 0, done.stderr
    session = json.loads((out / "sub-P01" / "session.json").read_text())
    assert session["state"] == "done" and session["completed"] == order
    assert session["restarts"] == {order[1]: 1}
    # finished data byte-identical
    assert _digests(out / "sub-P01" / "calib") == before["calib"]
    # (the first condition's ratings are added after all trials: files are only added, none changed)
    assert before["first"].items() <= _digests(out / "sub-P01" / f"cond-{order[0]}").items()
    assert hashlib.sha256((out / "participants.tsv").read_bytes()).hexdigest() == before["participants"]
    # the interrupted condition: kept aside, its bag recovered, restarted and finished
    aside = out / "sub-P01" / f"cond-{order[1]}.aborted-1"
    aside_events = read_events(aside / f"sub-P01_cond-{order[1]}_events.jsonl")
    assert aside_events[0]["kind"] == "trial_start" and aside_events[-1]["kind"] != "trial_end"
    torn = aside / f"sub-P01_cond-{order[1]}_bag"
    recovered = aside / f"sub-P01_cond-{order[1]}_bag-recovered"
    assert not is_complete(torn) and is_complete(recovered)
    kept = [m for m in read_bag(recovered) if m.topic == "/stretch/cmd_vel"]
    offset = aside_events[0]["clock_offset_ns"]  # log times are ROS time: the trial clock plus the offset
    assert f"tacnav.clock_offset_ns: '{offset}'" in (recovered / "metadata.yaml").read_text()
    assert len(kept) >= 100 and kept[100].log_time - offset == 5_000_000_000  # every tick up to the 5 s flush
    for cond in order:
        ev = read_events(out / "sub-P01" / f"cond-{cond}" / f"sub-P01_cond-{cond}_events.jsonl")
        assert ev[0]["kind"] == "trial_start" and ev[-1]["kind"] == "trial_end"
        assert (out / "sub-P01" / f"cond-{cond}" / f"sub-P01_cond-{cond}_ratings.tsv").exists()
        assert is_complete(out / "sub-P01" / f"cond-{cond}" / f"sub-P01_cond-{cond}_bag")
    kinds = [e["kind"] for e in read_events(out / "sub-P01" / "sub-P01_events.jsonl")]
    assert "resume" in kinds and kinds.count("ratings") == len(order)
