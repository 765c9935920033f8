"""``tacnav export bids``: the dataset's files, and the official validator's verdict on them.

The validator is the ``bids-validator-deno`` package from PyPI (the test
extra): a Deno binary and the validator's bundle, which carries the BIDS
schema and runs offline. Every TSV row is validated (``--max-rows -1``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from synthetic_study import CONDITIONS, ITEMS, RATINGS

from analysis.bids import export_bids
from analysis.loading import StudyDataError
from study.cli import main


def validate(dataset: Path) -> dict[str, Any]:
    """Run the official BIDS validator on ``dataset``; its JSON report."""
    exe = Path(sys.executable).parent / "bids-validator-deno"
    if not exe.exists():
        found = shutil.which("bids-validator-deno")
        if found is None:
            pytest.fail("bids-validator-deno is not installed: pip install -e '.[test]' (or tacnav[bids])")
        exe = Path(found)
    env = {**os.environ, "DENO_NO_UPDATE_CHECK": "1", "NO_COLOR": "1"}
    done = subprocess.run([str(exe), "--format", "json", "--max-rows", "-1", str(dataset)],
                          capture_output=True, text=True, timeout=300, env=env)
    assert done.stdout.strip(), f"validator printed nothing (exit {done.returncode}): {done.stderr[-2000:]}"
    return json.loads(done.stdout)


def errors(report: dict[str, Any]) -> list[str]:
    return [f"{i['code']} {i.get('subCode') or ''} {i.get('location', '')}"
            for i in report["issues"]["issues"] if i["severity"] == "error"]


@pytest.fixture(scope="module")
def exported(study_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    study = tmp_path_factory.mktemp("bids-src") / "study"
    shutil.copytree(study_dir, study)
    # a column another part of the lab adds (issue 14's demographics), with its own description
    parts = pd.read_csv(study / "participants.tsv", sep="\t", dtype=str)
    parts["handedness"] = ["right", "left", "ambidextrous", ""]
    parts.to_csv(study / "participants.tsv", sep="\t", index=False)
    (study / "participants.json").write_text(json.dumps(
        {"handedness": {"Description": "dominant hand", "Levels": {"right": "right hand", "left": "left hand"}}}))
    # an event kind tacnav does not describe (another part of the lab logs it): still a declared level
    log = study / "sub-P01" / "cond-voice" / "sub-P01_cond-voice_events.jsonl"
    lines = log.read_text().splitlines(keepends=True)
    lines.insert(2, json.dumps({"t_mono": json.loads(lines[1])["t_mono"], "t_wall": "2026-12-12T12:00:01Z",
                                "kind": "eye_tracker_sync", "pulse": 1}) + "\n")
    log.write_text("".join(lines))
    out = tmp_path_factory.mktemp("bids") / "dataset"
    assert main(["export", "bids", str(study), str(out)]) == 0
    return out


def test_validator_accepts_the_fixture_study(exported: Path) -> None:
    report = validate(exported)
    assert errors(report) == []
    assert report["summary"]["modalities"] == ["motion"] and report["summary"]["tasks"] == ["navigation"]
    assert len(report["summary"]["subjects"]) == 4


def test_demo_of_six_participants_validates_with_zero_errors(demo_study: Path, tmp_path: Path) -> None:
    out = tmp_path / "bids"
    assert main(["export", "bids", str(demo_study), str(out)]) == 0
    report = validate(out)
    assert errors(report) == []
    assert len(report["summary"]["subjects"]) == 6
    assert len(list(out.glob("sub-*/motion/*_motion.tsv"))) == 18
    desc = json.loads((out / "dataset_description.json").read_text())
    assert desc["Name"].endswith("(SIMULATED)") and "SIMULATED" in (out / "README.md").read_text()


def test_description_names_version_and_commit(exported: Path) -> None:
    desc = json.loads((exported / "dataset_description.json").read_text())
    assert desc["DatasetType"] == "raw" and desc["BIDSVersion"].startswith("1.")
    exporter = desc["GeneratedBy"][0]
    assert exporter["Name"] == "tacnav" and exporter["Version"]
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                            cwd=Path(__file__).parent).stdout.strip()
    assert f"git commit {commit}" in exporter["Description"]
    assert "SIMULATED" in desc["Name"]  # the fixture study is simulated


def test_participants_pass_through_every_column(exported: Path) -> None:
    parts = pd.read_csv(exported / "participants.tsv", sep="\t", dtype=str, keep_default_na=False)
    assert list(parts.columns) == ["participant_id", "order_index", "condition_order", "simulated", "handedness"]
    assert parts["handedness"].tolist() == ["right", "left", "ambidextrous", "n/a"]
    sidecar = json.loads((exported / "participants.json").read_text())
    assert set(sidecar) == set(parts.columns)
    assert sidecar["handedness"] == {  # the study's own description wins; a value it does not list is added
        "Description": "dominant hand",
        "Levels": {"left": "left hand", "right": "right hand", "ambidextrous": "ambidextrous (as recorded)"}}
    assert set(sidecar["simulated"]["Levels"]) == {"true"}  # the levels present (the fixture is all simulated)


def test_phenotype_has_every_rating_and_describes_items(exported: Path) -> None:
    ratings = pd.read_csv(exported / "phenotype" / "ratings.tsv", sep="\t").set_index("participant_id")
    assert list(ratings.index) == list(RATINGS)
    for pid, items in RATINGS.items():
        for item, values in items.items():
            assert [ratings.loc[pid, f"{item}_{c}"] for c in CONDITIONS] == list(values)
    sidecar = json.loads((exported / "phenotype" / "ratings.json").read_text())
    assert set(sidecar) - {"MeasurementToolMetadata"} == {"participant_id", *ratings.columns}
    mental = sidecar["mental_tactile"]
    assert (mental["Minimum"], mental["Maximum"]) == (1, 10)
    assert "How mentally demanding" in mental["Description"] and "inverted: higher is worse" in mental["Description"]
    assert "not inverted" in sidecar["intuitiveness_voice"]["Description"]
    assert all(f"{item}_voice" in sidecar for item in ITEMS)


def test_every_event_kind_is_a_described_level(exported: Path) -> None:
    levels = json.loads((exported / "task-navigation_events.json").read_text())["trial_type"]["Levels"]
    present = set()
    for path in exported.glob("sub-*/motion/*_events.tsv"):
        present |= set(pd.read_csv(path, sep="\t")["trial_type"])
    assert set(levels) == present and "eye_tracker_sync" in present
    assert levels["phase"].startswith("a task phase was reached")
    assert levels["eye_tracker_sync"].startswith("eye_tracker_sync: an event of tacnav's event log")


def test_motion_and_events_of_a_run(exported: Path, study_dir: Path) -> None:
    motion = exported / "sub-P01" / "motion"
    stem = "sub-P01_task-navigation_tracksys-odom_acq-voice"
    trajectory = pd.read_csv(study_dir / "sub-P01" / "cond-voice" / "sub-P01_cond-voice_trajectory.csv")
    rows = pd.read_csv(motion / f"{stem}_motion.tsv", sep="\t", header=None, na_values="n/a")
    channels = pd.read_csv(motion / f"{stem}_channels.tsv", sep="\t")
    assert rows.shape == (len(trajectory), len(channels))
    by_name = dict(zip(channels["name"], range(len(channels)), strict=True))
    assert rows[by_name["base_x"]].to_numpy() == pytest.approx(trajectory["x"].to_numpy(), nan_ok=True)
    assert rows[by_name["latency"]].to_numpy() == pytest.approx((trajectory["t"] - trajectory["t"][0]).to_numpy())
    sidecar = json.loads((motion / f"{stem}_motion.json").read_text())
    assert sidecar["TaskName"] == "navigation" and sidecar["MotionChannelCount"] == len(channels)
    assert sidecar["POSChannelCount"] == 2 and sidecar["LATENCYChannelCount"] == 1
    events = pd.read_csv(motion / "sub-P01_task-navigation_acq-voice_events.tsv", sep="\t")
    start = events[events["trial_type"] == "trial_start"].iloc[0]
    end = events[events["trial_type"] == "trial_end"].iloc[0]
    assert start["duration"] == pytest.approx(end["onset"] - start["onset"])
    phases = events[events["trial_type"] == "phase"]
    assert phases["value"].tolist() == ["start", "reached_table", "picked_bottle", "returned"]
    reached, picked = phases.iloc[1], phases.iloc[2]
    assert reached["duration"] == pytest.approx(picked["onset"] - reached["onset"])
    assert events["onset"].tolist() == pytest.approx((events["t_mono"] - trajectory["t"][0]).tolist())
    scans = pd.read_csv(exported / "sub-P01" / "sub-P01_scans.tsv", sep="\t")
    assert f"motion/{stem}_motion.tsv" in scans["filename"].tolist()


def test_sourcedata_keeps_the_study_as_recorded(exported: Path, study_dir: Path) -> None:
    source = exported / "sourcedata" / "tacnav"
    for rel in ("protocol.toml", "sub-P02/calib/sub-P02_calib-windows.npz",
                "sub-P02/cond-tactile/sub-P02_cond-tactile_bag/metadata.yaml"):
        assert (source / rel).read_bytes() == (study_dir / rel).read_bytes(), rel
    assert not (exported / ".bidsignore").exists()  # everything else has a BIDS place


def test_cli_refuses_an_existing_dataset_with_exit_5(exported: Path, study_dir: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    before = (exported / "participants.tsv").read_bytes()
    assert main(["export", "bids", str(study_dir), str(exported)]) == 5
    assert "already exists and is not empty" in capsys.readouterr().err
    assert (exported / "participants.tsv").read_bytes() == before


def test_refuses_a_non_empty_folder_and_the_study_itself(study_dir: Path, tmp_path: Path) -> None:
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="already exists and is not empty"):
        export_bids(study_dir, tmp_path / "out")
    assert (tmp_path / "out" / "keep.txt").read_text() == "mine"
    with pytest.raises(StudyDataError, match="inside the study folder"):
        export_bids(study_dir, study_dir / "bids")


def test_a_withdrawn_participant_is_left_out_of_the_dataset(fresh_study: Path, tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    from synthetic_study import mark_withdrawn

    mark_withdrawn(fresh_study, "sub-P02")
    out = tmp_path / "bids"
    assert main(["export", "bids", str(fresh_study), str(out)]) == 0
    assert "withdrawn, left out (their data stays in the study folder): sub-P02" in capsys.readouterr().out
    listed = pd.read_csv(out / "participants.tsv", sep="\t")["participant_id"].tolist()
    assert listed == [p for p in RATINGS if p != "sub-P02"]
    assert pd.read_csv(out / "phenotype" / "ratings.tsv", sep="\t")["participant_id"].tolist() == listed
    source = out / "sourcedata" / "tacnav"
    assert not (out / "sub-P02").exists() and not (source / "sub-P02").exists()
    assert "sub-P02" not in (source / "participants.tsv").read_text()
    assert (source / "sub-P01").is_dir() and (fresh_study / "sub-P02").is_dir()  # the study folder is untouched
