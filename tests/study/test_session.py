from __future__ import annotations

from pathlib import Path

import pytest

from interfaces.events import EventRecorder
from study.errors import ParticipantError, SessionStateError, StorageError
from study.protocol import load_protocol
from study.registry import StudyFolder
from study.session import Session, SessionModel, State

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


def test_full_walk_persists_every_transition(tmp_path: Path) -> None:
    rec = EventRecorder()
    path = tmp_path / "session.json"
    s = Session(SessionModel("P01", ["voice", "joystick", "tactile"]), path, rec)
    s.send("calibrate")
    assert SessionModel.read(path).state == "calibrating"
    s.send("calibrated")
    for cond in ["voice", "joystick", "tactile"]:
        assert s.state is State.BRIEFING and s.model.current == cond
        s.send("start_trial")
        assert SessionModel.read(path).state == "running"
        s.send("end_trial")
        s.send("submit_ratings")
    assert s.state is State.INTERVIEW and s.model.completed == ["voice", "joystick", "tactile"]
    s.send("finish")
    back = SessionModel.read(path)
    assert back.state == "done" and back.current is None and back.calibrated
    assert len(rec.of_kind("state")) == 12
    assert rec.of_kind("state")[0] == {
        "from": "registered",
        "to": "calibrating",
        "event": "calibrate",
        "condition": None,
    }


def test_after_all_runs_every_trial_then_rates_in_run_order(tmp_path: Path) -> None:
    rec = EventRecorder()
    path = tmp_path / "session.json"
    s = Session(SessionModel("P01", ["joystick", "tactile", "voice"], questionnaire_when="after_all"), path, rec)
    for e in ["calibrate", "calibrated"]:
        s.send(e)
    for cond in ["joystick", "tactile", "voice"]:
        assert s.state is State.BRIEFING and s.model.current == cond
        s.send("start_trial")
        s.send("end_trial")
    assert s.model.completed == ["joystick", "tactile", "voice"] and s.model.rated == []
    for cond in ["joystick", "tactile", "voice"]:
        assert s.state is State.QUESTIONNAIRE and s.model.current == cond
        assert SessionModel.read(path).current == cond  # a resume asks for this one
        s.send("submit_ratings")
    assert s.state is State.INTERVIEW and s.model.rated == ["joystick", "tactile", "voice"]
    moves = [(e["from"], e["to"]) for e in rec.of_kind("state")]
    assert moves[2:9] == [("briefing", "running"), ("running", "briefing"), ("briefing", "running"),
                          ("running", "briefing"), ("briefing", "running"), ("running", "questionnaire"),
                          ("questionnaire", "questionnaire")]


def test_after_each_rates_right_after_each_trial(tmp_path: Path) -> None:
    s = Session(SessionModel("P01", ["voice", "tactile"], questionnaire_when="after_each"), tmp_path / "s.json")
    for e in ["calibrate", "calibrated", "start_trial", "end_trial"]:
        s.send(e)
    assert s.state is State.QUESTIONNAIRE and s.model.current == "voice" and s.model.remaining == ["tactile"]
    s.send("submit_ratings")
    assert s.state is State.BRIEFING and s.model.current == "tactile"


def test_an_unknown_timing_is_refused() -> None:
    with pytest.raises(ValueError, match=r"questionnaire_when 'later': expected one of \['after_all', 'after_each'\]"):
        SessionModel("P01", ["voice"], questionnaire_when="later")


def test_a_session_file_from_before_rated_existed_resumes_its_questionnaire(tmp_path: Path) -> None:
    path = tmp_path / "session.json"
    path.write_text(
        '{"participant_id": "P01", "condition_order": ["voice", "tactile"], "state": "questionnaire", '
        '"completed": ["voice"], "current": "tactile", "calibrated": true, "restarts": {}, "simulated": true}'
    )
    model = SessionModel.read(path)
    assert model.completed == ["voice", "tactile"] and model.rated == ["voice"]
    assert model.questionnaire_when == "after_each" and model.unrated == ["tactile"]
    s = Session(model, path)
    s.send("submit_ratings")
    assert s.state is State.INTERVIEW


def test_event_not_allowed_names_event_and_state(tmp_path: Path) -> None:
    s = Session(SessionModel("P01", ["voice"]), tmp_path / "s.json")
    with pytest.raises(SessionStateError, match=r"event 'start_trial' is not allowed in state 'registered'"):
        s.send("start_trial")
    with pytest.raises(SessionStateError, match="'nonsense'"):
        s.send("nonsense")


def test_restart_counts_and_returns_to_briefing(tmp_path: Path) -> None:
    s = Session(SessionModel("P01", ["voice", "tactile"]), tmp_path / "s.json")
    for e in ["calibrate", "calibrated", "start_trial"]:
        s.send(e)
    s.send("restart")
    assert s.state is State.BRIEFING and s.model.current == "voice" and s.model.restarts == {"voice": 1}


def test_read_missing_session(tmp_path: Path) -> None:
    with pytest.raises(StorageError, match="nothing to resume"):
        SessionModel.read(tmp_path / "none.json")


def test_registry_orders_and_refuses_duplicates(tmp_path: Path) -> None:
    protocol = load_protocol(PILOT)
    study = StudyFolder.open_or_create(tmp_path / "s", protocol, simulated=True)
    rows = [study.register(f"P{i:02d}", simulated=True) for i in range(7)]
    assert [r.order_index for r in rows] == list(range(7))
    assert rows[6].condition_order == rows[0].condition_order
    assert len({r.condition_order for r in rows[:6]}) == 6
    with pytest.raises(ParticipantError, match="'P03' already exists"):
        study.register("P03", simulated=True)
    with pytest.raises(ParticipantError, match="unknown participant 'P99'"):
        study.require("P99")
    again = StudyFolder.open_or_create(tmp_path / "s", protocol, simulated=True)
    assert again.require("P03").condition_order == rows[3].condition_order
    assert (tmp_path / "s" / "protocol.toml").read_bytes() == PILOT.read_bytes()


def test_registry_refuses_other_protocol_and_foreign_folder(tmp_path: Path) -> None:
    protocol = load_protocol(PILOT)
    StudyFolder.open_or_create(tmp_path / "s", protocol, simulated=True)
    other = tmp_path / "other.toml"
    other.write_text(PILOT.read_text() + "\n# changed\n")
    with pytest.raises(StorageError, match="made with protocol sha256"):
        StudyFolder.open_or_create(tmp_path / "s", load_protocol(other), simulated=True)
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "x").write_text("x")
    with pytest.raises(StorageError, match="not empty and not a study folder"):
        StudyFolder.open_or_create(tmp_path / "junk", protocol, simulated=True)
