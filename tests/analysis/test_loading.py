"""Reading a study folder: what is read, and the errors for what is wrong."""

from __future__ import annotations

import json
import shutil

import pytest
from synthetic_study import DT, RUNS, mark_withdrawn, simulate

from analysis.bags import read_bag
from analysis.loading import StudyDataError, load_study, read_events


def test_loads_the_fixture(study_dir):
    study = load_study(study_dir)
    assert study.participant_ids == ["sub-P01", "sub-P02", "sub-P03", "sub-P04"]
    assert study.conditions == ["voice", "joystick", "tactile"]
    assert len(study.runs) == 12 and all(r.finished for r in study.runs)
    assert study.simulated is True
    assert study.protocol_hash_matches and study.notes == []
    assert len(study.ratings) == 4 * 3 * 6
    run = study.run("sub-P01", "voice")
    assert run is not None and run.end_reason == "returned" and run.bag is not None


def test_reads_the_real_bag(study_dir):
    run = load_study(study_dir).run("sub-P01", "voice")
    streams = read_bag(run.bag)
    samples, _ = simulate(RUNS[("sub-P01", "voice")])
    assert len(streams.odom) == len(samples) == len(streams.cmd)
    t, x, y, yaw, v = samples[5]
    row = streams.odom.iloc[5]
    assert row["t"] == pytest.approx(t) and row["x"] == pytest.approx(x) and row["y"] == pytest.approx(y)
    assert row["yaw"] == pytest.approx(yaw)
    assert row["linear"] == pytest.approx(v)
    assert streams.odom["t"].diff().dropna().round(6).unique().tolist() == [DT]
    assert streams.intents["intent"].tolist() == ["neutral", "speed_up"]


def test_protocol_hash_mismatch_is_flagged(fresh_study):
    with (fresh_study / "protocol.toml").open("a") as f:
        f.write("\n# edited after the study\n")
    study = load_study(fresh_study)
    assert not study.protocol_hash_matches
    assert study.notes[0].startswith("protocol hash mismatch")


def test_unfinished_and_aborted_runs_are_noted(fresh_study):
    folder = fresh_study / "sub-P02" / "cond-voice"
    events = folder / "sub-P02_cond-voice_events.jsonl"
    lines = events.read_text().splitlines()
    events.write_text("\n".join(lines[:-1]) + "\n" + lines[-1][:20])  # torn last line, no trial_end
    shutil.copytree(folder, fresh_study / "sub-P02" / "cond-voice.aborted-1")
    study = load_study(fresh_study)
    assert not study.run("sub-P02", "voice").finished
    assert any("sub-P02 voice: unfinished" in n for n in study.notes)
    assert any("aborted-1" in n for n in study.notes)


def test_missing_description_names_the_file(tmp_path):
    with pytest.raises(StudyDataError, match=r"dataset_description\.json: missing"):
        load_study(tmp_path)


def test_not_a_folder(tmp_path):
    with pytest.raises(StudyDataError, match="does not exist"):
        load_study(tmp_path / "nope")


def test_bad_rating_value_names_file_and_value(fresh_study):
    path = fresh_study / "sub-P03" / "cond-tactile" / "sub-P03_cond-tactile_ratings.tsv"
    path.write_text(path.read_text().replace("\tmental\t2\t", "\tmental\t11\t"))
    with pytest.raises(
        StudyDataError, match=r"sub-P03_cond-tactile_ratings\.tsv: value '11' is not an integer in 1\.\.10"
    ):
        load_study(fresh_study)


def test_unknown_rating_item(fresh_study):
    path = fresh_study / "sub-P01" / "cond-voice" / "sub-P01_cond-voice_ratings.tsv"
    path.write_text(path.read_text().replace("intuitiveness", "fun"))
    with pytest.raises(StudyDataError, match=r"item \['fun'\] is not in the protocol"):
        load_study(fresh_study)


def test_bad_condition_order(fresh_study):
    path = fresh_study / "participants.tsv"
    path.write_text(path.read_text().replace("voice,joystick,tactile", "voice,joystick,walking", 1))
    with pytest.raises(StudyDataError, match=r"participants\.tsv: condition_order 'voice,joystick,walking'"):
        load_study(fresh_study)


def test_missing_participant_column(fresh_study):
    path = fresh_study / "participants.tsv"
    path.write_text(path.read_text().replace("order_index", "order"))
    with pytest.raises(StudyDataError, match=r"missing columns \['order_index'\]"):
        load_study(fresh_study)


def test_malformed_event_line(tmp_path):
    path = tmp_path / "e.jsonl"
    path.write_text('{"t_mono": 1.0, "kind": "a"}\nnot json\n{"t_mono": 2.0, "kind": "b"}\n')
    with pytest.raises(StudyDataError, match=r"e\.jsonl:2: not JSON: 'not json'"):
        read_events(path)


def test_event_without_kind(tmp_path):
    path = tmp_path / "e.jsonl"
    path.write_text(json.dumps({"t_mono": 1.0}) + "\n")
    with pytest.raises(StudyDataError, match="expected an object with 't_mono' and 'kind'"):
        read_events(path)


def test_not_a_bag(tmp_path):
    (tmp_path / "bag").mkdir()
    with pytest.raises(StudyDataError, match="not a readable ROS 2 bag"):
        read_bag(tmp_path / "bag")


def test_withdrawn_participants_are_left_out_unless_asked_for(fresh_study):
    mark_withdrawn(fresh_study, "sub-P02")
    study = load_study(fresh_study)
    assert study.participant_ids == ["sub-P01", "sub-P03", "sub-P04"]
    assert set(study.ratings["participant_id"]) == {"sub-P01", "sub-P03", "sub-P04"}
    assert {r.participant_id for r in study.runs} == {"sub-P01", "sub-P03", "sub-P04"}
    assert study.withdrawn["participant_id"].tolist() == ["sub-P02"]
    assert any("sub-P02 withdrew (2026-01-01T00:00:00Z): left out of the analysis" in n for n in study.notes)
    everyone = load_study(fresh_study, include_withdrawn=True)
    assert everyone.participant_ids == ["sub-P01", "sub-P02", "sub-P03", "sub-P04"] and everyone.withdrawn.empty


def test_an_unknown_status_is_refused(fresh_study):
    mark_withdrawn(fresh_study, "sub-P02")
    path = fresh_study / "participants.tsv"
    path.write_text(path.read_text().replace("withdrawn\t", "paused\t"))
    with pytest.raises(StudyDataError, match=r"status 'paused' is not 'active' or 'withdrawn'"):
        load_study(fresh_study)
