"""A pilot's first participants: the whole report for any small study the platform can write.

Studies come from ``study_writer.py`` (the study layer's own writers): 1 to 7
participants, ratings from a narrow range (ties are common), missing ratings
files, timeouts and aborts, participants who stopped after any condition or
were killed mid-run. Every report must be written whole, parse as HTML, and
show in its statistics tables only finite numbers or a "not computable" note.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import html5lib
import pandas as pd
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from study_writer import ParticipantPlan, RunPlan, by_condition, write_study
from synthetic_study import PROTOCOL

from analysis.loading import load_study
from analysis.report import analyze, build_report
from interfaces.compat import tomllib

ITEMS = [i["key"] for i in tomllib.loads(PROTOCOL.read_text())["questionnaire"]["items"]]
NOT_COMPUTABLE = "not computable: "
_MEAN_SD = re.compile(r"-?\d+\.\d+ \u00b1 -?\d+\.\d+ \(n=\d+\)|-?\d+\.\d+ \(n=1, no SD\)|no data \(n=0\)")
_LABELS = ("metric", "pair (a vs b)", "n", "n (non-zero)", "df", "note")

ratings = st.fixed_dictionaries({k: st.integers(4, 6) for k in ITEMS})


@st.composite
def participant_plans(draw: st.DrawFn) -> ParticipantPlan:
    """How far one participant got and how each run ended."""
    begun = draw(st.integers(0, 3))  # conditions begun, in the participant's own order
    killed = begun > 0 and draw(st.booleans())  # withdrawn during the last one begun
    constant = draw(st.one_of(st.none(), ratings))  # the same answers everywhere: every pair tied
    runs: list[RunPlan | None] = []
    for i in range(3):
        if i >= begun:
            runs.append(None)
        elif killed and i == begun - 1:
            runs.append(RunPlan("killed"))
        else:
            rated = draw(st.sampled_from((True, True, True, False)))
            runs.append(RunPlan(
                end=draw(st.sampled_from(("returned", "returned", "timeout", "aborted"))),
                speed=draw(st.sampled_from((0.25, 0.3))),
                ratings=(constant or draw(ratings)) if rated else None,
            ))
    calibrated = begun > 0 or draw(st.booleans())  # calibration comes before the first condition
    return ParticipantPlan(tuple(runs), windows_per_intent=40 if calibrated else 0)


def _complete(answers: dict[str, int] | None = None) -> ParticipantPlan:
    answer = dict.fromkeys(ITEMS, 5) if answers is None else answers
    return ParticipantPlan((RunPlan(ratings=answer), RunPlan(speed=0.3, ratings=answer), RunPlan(ratings=answer)))


def _cells(table) -> tuple[list[str], list[list[str]]]:
    header = ["".join(th.itertext()).strip() for th in table.iter("th")]
    rows = [["".join(td.itertext()).strip() for td in tr.iter("td")] for tr in table.iter("tr")]
    return header, [r for r in rows if r]


def _is_finite_number(text: str) -> bool:
    try:
        return math.isfinite(float(text.removesuffix(" (Monte Carlo)")))
    except ValueError:
        return False


def check_report(path: Path, n_participants: int) -> None:
    """The report is whole, parses, and its statistics are finite or marked not computable."""
    text = path.read_text(encoding="utf-8")
    document = html5lib.HTMLParser(strict=True, namespaceHTMLElements=False).parse(text)
    headings = ["".join(h.itertext()) for tag in ("h2", "h3") for h in document.iter(tag)]
    for section in ("Questionnaire ratings", "Task metrics", "Trajectories", "Intent classification", "Provenance"):
        assert section in headings, section
    assert f"<strong>{n_participants}</strong> in participants.tsv" in text
    figures = {p.stem for p in (path.parent / "figures").glob("*.png")}
    assert {"ratings", "task_metrics", "trajectories"} <= figures
    timelines = list((path.parent / "figures" / "timelines").glob("*.png"))  # one per participant with a run
    assert text.count("data:image/png;base64,") == len(figures) + len(timelines)
    test_tables = 0
    for table in document.iter("table"):
        header, rows = _cells(table)
        if "p (exact)" in header:  # a Friedman or Wilcoxon table
            test_tables += 1
            for row in rows:
                cells = dict(zip(header, row, strict=True))
                numbers = [v for k, v in cells.items() if k not in _LABELS]
                if not all(_is_finite_number(v) for v in numbers):
                    assert cells.get("note", "").startswith(NOT_COMPUTABLE), cells
                    assert all(_is_finite_number(v) or v == "\N{EN DASH}" for v in numbers), cells
        elif header[1:4] == ["Voice", "Joystick", "Tac-Nav"] and len(header) == 4:  # mean +- SD
            for row in rows:
                assert all(_MEAN_SD.fullmatch(v) for v in row[1:]), row
    assert test_tables == 5  # Friedman and Wilcoxon, for the ratings and the task metrics; Friedman by run position
    out = path.parent / "tables"
    for name, rows in (("ratings_friedman", 7), ("ratings_wilcoxon", 21), ("task_friedman", 6), ("task_wilcoxon", 18),
                       ("position_friedman", 13)):
        tests = pd.read_csv(out / f"{name}.csv", dtype={"note": "string"})
        assert len(tests) == rows, name
        numeric = tests.drop(columns=["n", "k", "df", "n_nonzero"], errors="ignore").select_dtypes("number")
        finite = numeric.apply(lambda c: c.map(math.isfinite)).all(axis=1)
        notes = tests["note"].fillna("")
        assert (finite | notes.str.startswith(NOT_COMPUTABLE)).all(), tests[~finite]


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(plans=st.lists(participant_plans(), min_size=1, max_size=7))
@example(plans=[_complete()])  # one participant, every answer the same: nothing computable
@example(plans=[_complete(), ParticipantPlan((RunPlan(ratings=None), RunPlan("killed"), None))])
def test_any_small_study_gets_a_whole_report(
    plans: list[ParticipantPlan], tmp_path_factory: pytest.TempPathFactory
) -> None:
    root = write_study(tmp_path_factory.mktemp("small") / "study", plans)
    report = build_report(root, root / "derivatives" / "report", evaluate=False)
    check_report(report, len(plans))


def _rated(index: int, mental: dict[str, int]) -> ParticipantPlan:
    """All items rated 5 except ``mental`` (raw, per condition)."""
    return by_condition(index, {c: RunPlan(ratings=dict.fromkeys(ITEMS, 5) | {"mental": m}) for c, m in mental.items()})


def test_one_participant_report_says_why_no_test_is_computed(tmp_path: Path) -> None:
    root = write_study(tmp_path / "study", [_rated(0, {"voice": 7, "joystick": 5, "tactile": 3})])
    report = build_report(root, tmp_path / "report", evaluate=False)
    text = report.read_text(encoding="utf-8")
    check_report(report, 1)
    assert "Only 1 participant has complete within-subject data" in text
    assert ("<strong>No Friedman test can be computed</strong>: 7 of 7: 1 participant with a value in every "
            "condition (at least 2 needed)") in text
    # mental and so raw TLX vary across conditions (one non-zero difference per pair); the rest is tied
    assert (
        "6 of 21: 1 pair with a non-zero difference, of 1 (at least 2 needed); 15 of 21: the only pair is tied" in text
    )
    assert "5.00 (n=1, no SD)" in text
    friedman = pd.read_csv(tmp_path / "report" / "tables" / "ratings_friedman.csv")
    assert friedman["p_exact"].isna().all() and friedman["note"].str.startswith(NOT_COMPUTABLE).all()


def test_two_participants_tests_where_computable(tmp_path: Path) -> None:
    # mental (raw, voice/joystick/tactile): S01 7/5/5, S02 8/6/4 -> inverted 4/6/6 and 3/5/7
    plans = [_rated(0, {"voice": 7, "joystick": 5, "tactile": 5}), _rated(1, {"voice": 8, "joystick": 6, "tactile": 4})]
    root = write_study(tmp_path / "study", plans)
    result = analyze(load_study(root), evaluate=False)
    wilcoxon = {(r.metric, r.a, r.b): r for r in result.wilcoxon["ratings"]}
    # voice - tactile, oriented: 4 - 6 = -2 and 3 - 7 = -4: two non-zero pairs, exact p = 2/4
    vt = wilcoxon[("mental", "voice", "tactile")]
    assert (vt.n, vt.n_nonzero, vt.note) == (2, 2, "") and vt.p_exact == pytest.approx(0.5)
    # joystick - tactile: 0 and -2: one non-zero pair, not computable, p = 1 in Holm's family
    jt = wilcoxon[("mental", "joystick", "tactile")]
    assert jt.note == "not computable: 1 pair with a non-zero difference, of 2 (at least 2 needed)"
    # Holm over voice-joystick (-2, -2: p 0.5), voice-tactile (0.5), joystick-tactile (1): 3 * 0.5 -> 1
    assert vt.p_holm == pytest.approx(1.0)
    # Friedman, ranks (1, 2.5, 2.5) and (1, 2, 3): Q = 3.714 (tie-corrected), exact p = 12/36
    friedman = {r.metric: r for r in result.friedman["ratings"]}["mental"]
    assert friedman.statistic == pytest.approx(3.7142857) and friedman.p_exact == pytest.approx(1 / 3)
    assert {r.metric: r for r in result.friedman["ratings"]}["physical"].note == (
        "not computable: each of the 2 participants gave the same value in every condition")


def test_too_few_windows_are_left_out_of_the_offline_evaluation(tmp_path: Path) -> None:
    plans = [_complete(), ParticipantPlan(_complete().runs, windows_per_intent=4)]
    root = write_study(tmp_path / "study", plans)
    report = build_report(root, tmp_path / "report", evaluate=True)
    text = report.read_text(encoding="utf-8")
    per = pd.read_csv(tmp_path / "report" / "tables" / "classification_per_participant.csv")
    assert per["participant_id"].tolist() == ["sub-S01"] and per["source"].tolist() == ["sub-S01_calib-windows.npz"]
    assert "Not evaluated offline" in text and "sub-S02: 4 windows of intent 0 are too few" in text
    assert "(n=1, no SD)" in text  # one participant's accuracy


def test_no_participant_with_enough_windows_falls_back_to_the_reports(tmp_path: Path) -> None:
    root = write_study(tmp_path / "study", [ParticipantPlan(_complete().runs, windows_per_intent=4)])
    result = analyze(load_study(root), evaluate=True)
    assert result.classification is not None
    assert result.classification.source.startswith("calibration reports (no participant's windows")
    assert list(result.classification.excluded) == ["sub-S01"]
