"""Command-line errors are one line naming the bad value; nothing is overwritten."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from study.cli import main
from study.demo import prepare_out
from study.errors import DataRefusalError, StorageError

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def test_resume_unknown_participant(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["session", "--protocol", str(PILOT), "--participant", "P09", "--robot", "sim",
                 "--simulate-participant", "--out", str(tmp_path / "s"), "--resume"])
    assert code == 2
    assert "participant 'P09' has no session" in _one_line_error(capsys)


def test_bad_participant_id(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["session", "--protocol", str(PILOT), "--participant", "../P1", "--robot", "sim",
                 "--dry-run", "--out", str(tmp_path / "s")])
    assert code == 2 and "participant ID '../P1'" in _one_line_error(capsys)
    assert not (tmp_path / "s").exists()


def test_protocol_missing_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(PILOT.read_text().replace("timeout_s = 300.0\n", ""))
    code = main(["session", "--protocol", str(bad), "--participant", "P01", "--robot", "sim",
                 "--dry-run", "--out", str(tmp_path / "s")])
    assert code == 3 and "[task] is missing key 'timeout_s'" in _one_line_error(capsys)


def test_simulated_participant_needs_sim_devices(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["session", "--protocol", str(PILOT), "--participant", "P01", "--robot", "dds",
                 "--simulate-participant", "--out", str(tmp_path / "s")])
    # on the real path it needs the fake skin's port (tests/study/test_dry_run_e2e.py); never the simulated skin
    assert code == 2 and "--simulate-participant on the real path needs --sensor PORT" in _one_line_error(capsys)


def test_demo_out_is_never_replaced_silently(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(StorageError, match="already exists and is not empty"):
        prepare_out(out, force=False)
    with pytest.raises(StorageError, match="not a simulated study"):
        prepare_out(out, force=True)
    (out / "dataset_description.json").write_text(json.dumps({"simulated": False}))
    with pytest.raises(StorageError, match="not a simulated study"):
        prepare_out(out, force=True)
    assert (out / "notes.txt").read_text() == "mine"
    (out / "dataset_description.json").write_text(json.dumps({"simulated": True}))
    prepare_out(out, force=True)
    assert not out.exists()
    prepare_out(out, force=False)  # absent: fine


def test_demo_rejects_zero_participants(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--participants", "0", "--out", str(tmp_path / "d")]) == 2
    assert "--participants 0: expected an integer >= 1" in _one_line_error(capsys)


def test_new_session_refuses_existing_participant(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from study.protocol import load_protocol
    from study.registry import StudyFolder

    study = StudyFolder.open_or_create(tmp_path / "s", load_protocol(PILOT), simulated=True)
    study.register("P01", simulated=True)
    before = (tmp_path / "s" / "participants.tsv").read_bytes()
    code = main(["session", "--protocol", str(PILOT), "--participant", "P01", "--robot", "sim",
                 "--simulate-participant", "--out", str(tmp_path / "s")])
    assert code == 5 and "participant 'P01' already exists" in _one_line_error(capsys)
    assert (tmp_path / "s" / "participants.tsv").read_bytes() == before


def _sim_study_with(tmp_path: Path, *rows: tuple[str, bool]) -> Path:
    """A simulated study folder whose participants.tsv lists ``rows`` (ID, simulated), each with a folder."""
    from study.protocol import load_protocol
    from study.registry import StudyFolder
    from study.storage import ParticipantRow, write_participants

    out = tmp_path / "out"
    study = StudyFolder.open_or_create(out, load_protocol(PILOT), simulated=True)
    write_participants(
        study.layout.participants,
        [ParticipantRow(pid, i, ("voice", "joystick", "tactile"), sim) for i, (pid, sim) in enumerate(rows)],
    )
    for pid, _ in rows:
        (out / f"sub-{pid}").mkdir()
        (out / f"sub-{pid}" / "notes.txt").write_text("recorded")
    return out


def test_demo_force_keeps_a_folder_holding_one_real_participant(tmp_path: Path) -> None:
    out = _sim_study_with(tmp_path, ("S01", True), ("P02", False))
    with pytest.raises(DataRefusalError, match=r"participant\(s\) \['P02'\] are real\): refusing to replace it"):
        prepare_out(out, force=True)
    assert (out / "sub-P02" / "notes.txt").read_text() == "recorded"


def test_demo_force_keeps_an_unlisted_or_real_marked_participant_folder(tmp_path: Path) -> None:
    out = _sim_study_with(tmp_path, ("S01", True))
    (out / "sub-X9").mkdir()
    with pytest.raises(DataRefusalError, match=r"sub-X9/ is not listed in participants\.tsv"):
        prepare_out(out, force=True)
    (out / "sub-X9").rmdir()
    (out / "sub-S01" / "session.json").write_text(json.dumps({"simulated": False}))
    with pytest.raises(DataRefusalError, match=r"sub-S01/session\.json is not marked simulated"):
        prepare_out(out, force=True)
    (out / "sub-S01" / "session.json").write_text(json.dumps({"simulated": True}))
    prepare_out(out, force=True)  # all simulated: replaced
    assert not out.exists()


def test_lsl_without_pylsl_fails_before_anything_is_registered(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(__import__("sys").modules, "pylsl", None)  # `import pylsl` raises ImportError
    code = main(["session", "--protocol", str(PILOT), "--participant", "P01", "--robot", "sim", "--sensor", "sim",
                 "--dry-run", "--simulate-participant", "--lsl", "--out", str(tmp_path / "s")])
    assert code == 3 and 'pip install "tacnav[lsl]"' in _one_line_error(capsys)
    assert not (tmp_path / "s").exists()  # no study folder, no participant, no spent order
    code = main(["demo", "--participants", "1", "--lsl", "--out", str(tmp_path / "d")])
    assert code == 3 and 'pip install "tacnav[lsl]"' in _one_line_error(capsys)
    assert not (tmp_path / "d").exists()
