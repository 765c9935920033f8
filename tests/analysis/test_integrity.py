"""The report's first screen: data-integrity facts per participant (simulated parts, preflight,
faults, e-stops, resumes), read from the files the study wrote."""

from __future__ import annotations

import json
from pathlib import Path

from analysis.html import render_report
from analysis.integrity import integrity_table
from analysis.loading import load_study
from analysis.report import analyze


def _event(kind: str, t: float = 1001.0, **fields: object) -> str:
    return json.dumps({"t_mono": t, "t_wall": "2026-12-12T12:00:01Z", "kind": kind, **fields})


def _add_records(root: Path) -> None:
    sub = root / "sub-P01"
    preflight = [{"name": "robot", "status": "pass", "summary": "dds domain 7: odometry 30.0 Hz"},
                 {"name": "sensor", "status": "warn", "summary": "dead taxels after the tare: (1, 2)"}]
    (sub / "session.json").write_text(json.dumps({
        "state": "done", "restarts": {"tactile": 1}, "simulated": False, "dry_run": False,
        "provenance": [{"simulated_components": [], "preflight": preflight},
                       {"simulated_components": ["sensor"], "preflight": preflight[:1]}],
    }))
    with (sub / "sub-P01_events.jsonl").open("a") as f:
        f.write(_event("resume", state="running", condition="tactile") + "\n")
    events = sub / "cond-voice" / "sub-P01_cond-voice_events.jsonl"
    lines = events.read_text().splitlines()
    extra = [_event("fault", reason="link_lost", detail="no odometry"), _event("fault", reason="link_restored"),
             _event("fault", reason="link_lost", detail="again"), _event("safety", reason="estop", detail="console"),
             _event("safety", reason="estop", detail="runstop")]
    events.write_text("\n".join([lines[0], *extra, *lines[1:]]) + "\n")


def test_integrity_facts_per_participant(fresh_study: Path) -> None:
    _add_records(fresh_study)
    table = integrity_table(load_study(fresh_study)).set_index("participant_id")
    p01 = table.loc["sub-P01"]
    assert p01["data"] == "simulated"  # the fixture's participants.tsv says simulated
    assert p01["simulated_parts"] == "sensor"
    assert p01["preflight"] == "run 1: sensor warn: dead taxels after the tare: (1, 2) | run 2: all passed"
    assert p01["faults"] == "link_lost \N{MULTIPLICATION SIGN}2, link_restored \N{MULTIPLICATION SIGN}1"
    assert p01["estops"] == "console \N{MULTIPLICATION SIGN}1, runstop \N{MULTIPLICATION SIGN}1"
    assert (p01["resumes"], p01["restarted"]) == (1, "tactile \N{MULTIPLICATION SIGN}1")
    p02 = table.loc["sub-P02"]  # a folder from before these records
    assert (p02["simulated_parts"], p02["preflight"], p02["faults"], p02["estops"], p02["resumes"]) == (
        "all (simulated study)", "not recorded", "none", "none", 0)


def test_the_first_screen_shows_them(fresh_study: Path) -> None:
    _add_records(fresh_study)
    html = render_report(analyze(load_study(fresh_study), evaluate=False), [])
    first = html[: html.index("</header>")]
    assert "Data integrity per participant" in first
    assert "run 1: sensor warn: dead taxels after the tare: (1, 2)" in first
    assert "link_lost \N{MULTIPLICATION SIGN}2" in first and "runstop \N{MULTIPLICATION SIGN}1" in first
