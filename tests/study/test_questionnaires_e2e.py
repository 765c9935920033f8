"""The end-of-session questionnaires, end to end: the paper's timing and the standard NASA-TLX.

Both protocols run through ``tacnav demo --protocol FILE`` and ``tacnav analyze``;
a session killed with SIGKILL during the questionnaires after the last trial
resumes with ``--resume`` and loses no submitted questionnaire and repeats none.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from study.cli import main
from study.participant_sim import SimulatedParticipant
from study.protocol import load_protocol
from study.registry import StudyFolder
from study.runner import run_participant
from study.sim_env import SimEnvironment
from study.storage import read_events

PROTOCOLS = Path(__file__).resolve().parents[2] / "protocols"


def small(tmp_path: Path, name: str) -> Path:
    """``protocols/<name>`` with a short calibration and a 20 s trial timeout (a test budget)."""
    text = (PROTOCOLS / name).read_text()
    for old, new in (("samples_per_intent = 40", "samples_per_intent = 10"), ("timeout_s = 300.0", "timeout_s = 20.0")):
        assert old in text
        text = text.replace(old, new)
    out = tmp_path / f"small-{name}"
    out.write_text(text)
    return out


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f, delimiter="\t"))


@pytest.mark.parametrize("name", ["pilot.toml", "nasa-tlx.toml"])
def test_demo_and_analyze_rate_after_all_trials(tmp_path: Path, name: str, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "study"
    assert main(["demo", "--protocol", str(small(tmp_path, name)), "--participants", "2", "--out", str(out),
                 "--no-report", "--jobs", "1"]) == 0
    protocol = load_protocol(out / "protocol.toml")
    tlx = protocol.questionnaire.pairwise_weights
    for pid in ("S01", "S02"):
        session = json.loads((out / f"sub-{pid}" / "session.json").read_text())
        assert session["state"] == "done" and session["questionnaire_when"] == "after_all"
        assert session["rated"] == session["completed"] == session["condition_order"]
        moves = [
            (e["from"], e["to"], e.get("condition"))
            for e in read_events(out / f"sub-{pid}" / f"sub-{pid}_events.jsonl")
            if e["kind"] == "state"
        ]
        first_questionnaire = next(i for i, m in enumerate(moves) if m[1] == "questionnaire")
        assert [m[1] for m in moves[first_questionnaire - 5 : first_questionnaire]].count(
            "running"
        ) == 3  # all trials first
        assert [m[2] for m in moves if m[1] == "questionnaire"] == session["condition_order"]  # rated in run order
        for cond in session["condition_order"]:
            folder = out / f"sub-{pid}" / f"cond-{cond}"
            ratings = _rows(folder / f"sub-{pid}_cond-{cond}_ratings.tsv")
            assert [r["item"] for r in ratings] == [i.key for i in protocol.questionnaire.items]
            values = [int(r["value"]) for r in ratings]
            assert all(protocol.questionnaire.scale[0] <= v <= protocol.questionnaire.scale[1] for v in values)
            assert all(v % protocol.questionnaire.step == 0 for v in values)
            pairs = folder / f"sub-{pid}_cond-{cond}_tlx-pairs.tsv"
            assert pairs.exists() == tlx
            if tlx:
                rows = _rows(pairs)
                assert len(rows) == 15 and len({frozenset((r["first"], r["second"])) for r in rows}) == 15
    capsys.readouterr()
    assert main(["analyze", str(out), "--no-evaluate"]) == 0
    report = Path(capsys.readouterr().out.strip())
    tables = report.parent / "tables"
    assert (tables / "weighted_tlx_per_participant.csv").exists() == tlx
    text = report.read_text()
    assert ("Weighted TLX" in text) == tlx and "Order (position) effects" in text
    with (tables / "ratings_wide.csv").open() as f:
        wide = list(csv.DictReader(f))
    assert len(wide) == 2
    assert all((f"weighted_tlx_{c}" in wide[0]) == tlx for c in protocol.study.conditions)  # beside raw_tlx_<c>
    if tlx:
        with (tables / "weighted_tlx_per_participant.csv").open() as f:
            weights = list(csv.DictReader(f))
        assert len(weights) == 6 and all(sum(int(r[f"w_{s.key}"]) for s in protocol.questionnaire.tlx_subscales) == 15
                                         for r in weights)


def _session_cmd(protocol: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "study.cli", "session", "--protocol", str(protocol), "--participant", "P01",
            "--robot", "sim", "--sensor", "sim", "--simulate-participant", "--out", str(out), *extra]


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("name", ["pilot.toml", "nasa-tlx.toml"])
def test_kill9_during_the_end_of_session_questionnaires_then_resume(tmp_path: Path, name: str) -> None:
    protocol = small(tmp_path, name)
    out = tmp_path / "study"
    session_json = out / "sub-P01" / "session.json"
    # --pace 4: the trials run 4x real time and the simulated participant takes 3 s per rating item
    # (2 s per comparison) of simulated time, so the questionnaires last long enough to be killed in
    proc = subprocess.Popen(_session_cmd(protocol, out, "--pace", "4"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 240
        while True:  # until the first questionnaire is saved and the second is being answered
            model = json.loads(session_json.read_text()) if session_json.exists() else {}
            if model.get("state") == "questionnaire" and len(model.get("rated", [])) == 1:
                break
            if proc.poll() is not None:
                pytest.fail(
                    f"session ended before its second questionnaire: {proc.stderr.read() if proc.stderr else ''}"
                )
            if time.monotonic() > deadline:
                pytest.fail("timed out waiting for the second questionnaire")
            time.sleep(0.05)
        order = model["condition_order"]
        first = out / "sub-P01" / f"cond-{order[0]}"
        saved = {p.name: _digest(p) for p in first.iterdir() if p.is_file()}
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if proc.stderr is not None:
            proc.stderr.close()
    assert f"sub-P01_cond-{order[0]}_ratings.tsv" in saved
    assert not (out / "sub-P01" / f"cond-{order[1]}" / f"sub-P01_cond-{order[1]}_ratings.tsv").exists()

    done = subprocess.run(_session_cmd(protocol, out, "--pace", "0", "--resume"), capture_output=True, text=True,
                          cwd=tmp_path, timeout=240)
    assert done.returncode == 0, done.stderr
    model = json.loads(session_json.read_text())
    assert model["state"] == "done" and model["rated"] == order and model["restarts"] == {}
    assert {p.name: _digest(p) for p in first.iterdir() if p.is_file()} == saved  # not asked again, not rewritten
    events = read_events(out / "sub-P01" / "sub-P01_events.jsonl")
    rated = [e["condition"] for e in events if e["kind"] == "ratings"]
    assert rated == order  # each questionnaire once: none lost, none repeated
    if load_protocol(protocol).questionnaire.pairwise_weights:
        assert [e["condition"] for e in events if e["kind"] == "tlx_pairs"] == order
    for cond in order:
        assert (out / "sub-P01" / f"cond-{cond}" / f"sub-P01_cond-{cond}_ratings.tsv").exists()


class _CountingEnv(SimEnvironment):
    """The simulated environment, counting the questionnaires it is asked for."""

    def __init__(self, *args, **kwargs) -> None:  # noqa: ANN002, ANN003
        super().__init__(*args, **kwargs)
        self.asked: list[str] = []

    def questionnaire(self, condition, outcome):  # noqa: ANN001, ANN201
        self.asked.append(condition)
        return super().questionnaire(condition, outcome)


def test_a_ratings_file_saved_before_a_kill_is_kept_and_its_event_logged(tmp_path: Path) -> None:
    protocol = load_protocol(small(tmp_path, "pilot.toml"))
    study = StudyFolder.open_or_create(tmp_path / "study", protocol, simulated=True)
    study.register("P01", simulated=True)
    env = _CountingEnv(protocol, SimulatedParticipant(0, 0))
    from study.session import State

    model = run_participant(study, "P01", env, until=State.QUESTIONNAIRE)
    first = model.current
    # the kill came after the first ratings file was written, before its event and the transition
    ratings = study.layout.cond_file("P01", first, "ratings.tsv")
    ratings.write_text("participant_id\tcondition\titem\tvalue\tsimulated\n" + "".join(
        f"sub-P01\t{first}\t{item.key}\t5\ttrue\n" for item in protocol.questionnaire.items))
    before = _digest(ratings)
    run_participant(study, "P01", env, resume=True)
    assert first not in env.asked and len(env.asked) == 2
    assert _digest(ratings) == before
    events = read_events(study.layout.session_events("P01"))
    logged = [e for e in events if e["kind"] == "ratings"]
    assert [e["condition"] for e in logged] == model.condition_order
    assert logged[0].get("recovered_from") == ratings.name
