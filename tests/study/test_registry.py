"""A study folder is real or simulated for life, fixed at creation."""

from __future__ import annotations

from pathlib import Path

import pytest

from study.cli import main
from study.errors import DataRefusalError
from study.protocol import load_protocol
from study.registry import StudyFolder

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


def test_a_simulated_study_takes_no_real_participant(tmp_path: Path) -> None:
    protocol = load_protocol(PILOT)
    study = StudyFolder.open_or_create(tmp_path / "s", protocol, simulated=True)
    study.register("DRY01", simulated=True, dry_run=True)
    before = (tmp_path / "s" / "participants.tsv").read_bytes()
    with pytest.raises(DataRefusalError, match=r"is a simulated study \(the demo or a dry run\): a real participant"):
        StudyFolder.open_or_create(tmp_path / "s", protocol, simulated=False)
    with pytest.raises(DataRefusalError, match="a real participant cannot join it"):
        study.register("P01", simulated=False)
    assert (tmp_path / "s" / "participants.tsv").read_bytes() == before
    assert not (tmp_path / "s" / "sub-P01").exists()


def test_a_real_study_takes_no_simulated_or_dry_run_participant(tmp_path: Path) -> None:
    protocol = load_protocol(PILOT)
    study = StudyFolder.open_or_create(tmp_path / "s", protocol, simulated=False)
    study.register("P01", simulated=False)
    with pytest.raises(DataRefusalError, match="is a real study: a simulated or dry-run participant cannot join it"):
        StudyFolder.open_or_create(tmp_path / "s", protocol, simulated=True)
    for kwargs in ({"simulated": True}, {"simulated": False, "dry_run": True}):
        with pytest.raises(DataRefusalError, match="is a real study"):
            study.register("DRY01", **kwargs)
    assert [r.participant_id for r in study.participants()] == ["P01"]


def test_a_real_session_into_a_dry_run_folder_exits_5(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    StudyFolder.open_or_create(tmp_path / "s", load_protocol(PILOT), simulated=True).register("DRY01", simulated=True)
    before = (tmp_path / "s" / "participants.tsv").read_bytes()
    code = main(["session", "--protocol", str(PILOT), "--participant", "P01", "--robot", "dds",
                 "--sensor", "/dev/ttyACM9", "--out", str(tmp_path / "s")])
    assert code == 5 and "is a simulated study" in capsys.readouterr().err
    assert (tmp_path / "s" / "participants.tsv").read_bytes() == before
