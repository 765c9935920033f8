from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from interfaces.clock import ManualClock
from study.errors import ParticipantError, StorageError
from study.storage import EventLog, TsvAppender, atomic_write, read_events, validate_participant_id


@pytest.mark.parametrize("pid", ["P01", "sub-P01", "abc123", "Z"])
def test_good_ids(pid: str) -> None:
    assert validate_participant_id(pid) == pid.removeprefix("sub-")


@pytest.mark.parametrize("pid", ["", "../x", "P 01", "P/01", "a.b", "x" * 17, "P-01", "é1"])
def test_bad_ids(pid: str) -> None:
    with pytest.raises(ParticipantError, match="expected 1 to 16 letters and digits"):
        validate_participant_id(pid)


def test_atomic_write_replaces_whole_file(tmp_path: Path) -> None:
    f = tmp_path / "a.json"
    atomic_write(f, "old")
    atomic_write(f, b"new")
    assert f.read_bytes() == b"new"
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def _full_disk_write(fd: int, data: object) -> int:
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_disk_full_keeps_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    f = tmp_path / "a.json"
    atomic_write(f, "precious")
    monkeypatch.setattr(os, "write", _full_disk_write)
    with pytest.raises(StorageError, match="disk full while writing .*a.json"):
        atomic_write(f, "new")
    monkeypatch.undo()
    assert f.read_text() == "precious"
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_event_log_lines_and_stamps(tmp_path: Path) -> None:
    clock = ManualClock(5.0)
    path = tmp_path / "e.jsonl"
    with EventLog(path, clock) as log:
        log("trial_start", condition="voice")
        clock.advance(0.5)
        log("command", linear=0.1, angular=0.0)
    with EventLog(path, clock) as log:  # reopened: appends
        log("trial_end", reason="returned")
    events = read_events(path)
    assert [e["kind"] for e in events] == ["trial_start", "command", "trial_end"]
    assert events[1]["t_mono"] == 5.5 and events[1]["linear"] == 0.1
    assert events[0]["t_wall"].endswith("Z")


def test_event_log_disk_full_leaves_no_torn_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "e.jsonl"
    log = EventLog(path, ManualClock())
    log("trial_start", condition="voice")
    before = path.read_bytes()
    real_write = os.write

    def half_write(fd: int, data: bytes) -> int:
        return real_write(fd, data[: len(data) // 2])  # a short write, as on a full disk

    monkeypatch.setattr(os, "write", half_write)
    with pytest.raises(StorageError, match="disk full"):
        log("command", linear=0.1, angular=0.0)
    monkeypatch.undo()
    assert path.read_bytes() == before
    log.close()


def test_torn_last_line_is_ignored(tmp_path: Path) -> None:
    path = tmp_path / "e.jsonl"
    path.write_text('{"kind": "a"}\n{"kind": "b"}\n{"kin')
    assert [e["kind"] for e in read_events(path)] == ["a", "b"]


def test_tsv_appender(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    t = TsvAppender(path, ["t", "x", "intent"])
    t.append({"t": 0.05, "x": 1.0, "intent": None})
    t.close()
    t = TsvAppender(path, ["t", "x", "intent"])
    t.append({"t": 0.1, "x": 2, "intent": "stop"})
    t.close()
    assert path.read_text() == "t,x,intent\n0.05,1,\n0.1,2,stop\n"
