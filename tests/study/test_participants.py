"""Participants' records: fields at registration, withdrawal (data kept, order row freed), tacnav status."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
from pathlib import Path

import pytest

from study.cli import main
from study.errors import ParticipantError
from study.participant_sim import SimulatedParticipant
from study.protocol import ParticipantField, ParticipantsSpec, load_protocol
from study.registry import StudyFolder
from study.runner import run_participant
from study.sim_env import SimEnvironment

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"
FIELDS = (
    ParticipantField("age_band", "Age band, years", ("18-29", "30-44", "45-64", "65+")),
    ParticipantField("handedness", "Dominant hand", ("left", "right", "ambidextrous")),
    ParticipantField("notes", "Free text"),
)


@pytest.fixture
def study(tmp_path: Path) -> StudyFolder:
    protocol = dataclasses.replace(load_protocol(PILOT), participants=ParticipantsSpec(fields=FIELDS))
    return StudyFolder.open_or_create(tmp_path / "study", protocol, simulated=True)


def _tsv(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f, delimiter="\t"))


def test_fields_are_checked_written_and_described(study: StudyFolder) -> None:
    study.register("P01", simulated=True, info={"age_band": "65+", "handedness": "left"})
    rows = _tsv(study.layout.participants)
    assert rows[0]["age_band"] == "65+" and rows[0]["handedness"] == "left" and rows[0]["notes"] == "n/a"
    assert rows[0]["status"] == "active"
    sidecar = json.loads(study.layout.participants_sidecar.read_text())
    assert list(sidecar) == list(rows[0])  # every column described, in order
    assert sidecar["age_band"]["Levels"] == {
        "18-29": "18-29",
        "30-44": "30-44",
        "45-64": "45-64",
        "65+": "65+",
        "n/a": "n/a",
    }
    with pytest.raises(
        ParticipantError, match=r"handedness = 'both': expected one of \['left', 'right', 'ambidextrous', 'n/a'\]"
    ):
        study.register("P02", simulated=True, info={"handedness": "both"})
    with pytest.raises(ParticipantError, match=r"field\(s\) \['shoe_size'\] are not in the protocol's"):
        study.register("P02", simulated=True, info={"shoe_size": "42"})
    assert [r.participant_id for r in study.participants()] == ["P01"]  # nothing registered by a refusal


def test_withdrawal_keeps_the_data_and_frees_the_order_row(study: StudyFolder) -> None:
    rows = [study.register(f"P{i:02d}", simulated=True) for i in range(1, 7)]
    assert len({r.condition_order for r in rows}) == 6  # the whole square, once
    marker = study.layout.sub("P03") / "cond-voice"
    marker.mkdir()
    (marker / "kept.txt").write_text("recorded data")
    before = hashlib.sha256((marker / "kept.txt").read_bytes()).hexdigest()
    withdrawn = study.withdraw("P03", "felt unwell")
    assert withdrawn.status == "withdrawn" and withdrawn.withdrawn_wall
    assert hashlib.sha256((marker / "kept.txt").read_bytes()).hexdigest() == before
    record = json.loads(study.layout.withdrawal("P03").read_text())
    assert record["reason"] == "felt unwell" and record["state"] is None
    assert "felt unwell" not in study.layout.participants.read_text()  # the reason stays out of the shared table
    events = [json.loads(line) for line in study.layout.session_events("P03").read_text().splitlines()]
    assert events[-1]["kind"] == "withdrawn" and events[-1]["reason"] == "felt unwell"
    # the next registration gets P03's row, the one after the lowest row again
    seventh = study.register("P07", simulated=True)
    assert seventh.condition_order == rows[2].condition_order and seventh.order_index == 6
    eighth = study.register("P08", simulated=True)
    assert eighth.condition_order == rows[0].condition_order
    statuses = {r.participant_id: r.status for r in study.participants()}
    assert statuses["P03"] == "withdrawn" and statuses["P07"] == "active"


def test_withdrawal_refusals(study: StudyFolder) -> None:
    study.register("P01", simulated=True)
    with pytest.raises(ParticipantError, match=r"withdrawing 'P01': --reason is empty"):
        study.withdraw("P01", "  ")
    with pytest.raises(ParticipantError, match=r"unknown participant 'P09'"):
        study.withdraw("P09", "x")
    study.withdraw("P01", "moved away")
    with pytest.raises(ParticipantError, match=r"participant 'P01' already withdrew"):
        study.withdraw("P01", "again")


def test_a_withdrawn_participant_is_not_resumed(study: StudyFolder) -> None:
    study.register("P01", simulated=True)
    study.withdraw("P01", "stopped")
    env = SimEnvironment(study.protocol, SimulatedParticipant(0, 0))
    with pytest.raises(ParticipantError, match=r"participant 'P01' withdrew .*not continued"):
        run_participant(study, "P01", env, resume=True)


def test_participant_withdraw_and_status_commands(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    study = StudyFolder.open_or_create(tmp_path / "s", load_protocol(PILOT), simulated=True)
    for i in range(1, 4):
        study.register(f"P{i:02d}", simulated=True)
    assert main(["participant", "withdraw", "P02", "--reason", "fatigue", "--study", str(tmp_path / "s")]) == 0
    out = capsys.readouterr().out
    assert "participant P02 withdrawn" in out and "next participant's order: joystick, tactile, voice" in out
    assert main(["status", str(tmp_path / "s")]) == 0
    out = capsys.readouterr().out
    assert "sub-P02" in out and "withdrawn" in out and "sub-P01" in out and "not started" in out
    assert "next participant: row 1, order joystick, tactile, voice" in out
    assert main(["status", str(tmp_path / "nothing")]) != 0
    assert "is not a study folder" in capsys.readouterr().err


def test_info_from_the_command_line_and_the_terminal() -> None:
    from study.commands.registration import participant_info

    answers = iter(["both", "right", ""])  # a wrong answer is asked again; an empty free text too
    asked: list[str] = []

    def ask(prompt: str) -> str:
        asked.append(prompt)
        return next(answers, "n/a")

    info = participant_info(FIELDS, ["age_band=30-44"], ask=ask)
    assert info == {"age_band": "30-44", "handedness": "right", "notes": "n/a"}
    assert asked[0] == "Dominant hand [left / right / ambidextrous / n/a]: " and asked[-1].startswith(
        "Free text [text, or n/a]"
    )
    assert participant_info(FIELDS, [], ask=None) == {}  # not interactive: nothing asked, the study fills n/a
    with pytest.raises(ParticipantError, match=r"--info 'age_band:65\+': expected KEY=VALUE"):
        participant_info(FIELDS, ["age_band:65+"], ask=None)
    with pytest.raises(ParticipantError, match=r"--info 'shoe': not a field of the protocol's \[participants\]"):
        participant_info(FIELDS, ["shoe=42"], ask=None)
