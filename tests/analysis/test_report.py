"""The report: files written, the first screen, self-containment, the CLI."""

from __future__ import annotations

import base64
import re

import pandas as pd
import pytest

from analysis.html import render_report
from analysis.loading import load_study
from analysis.report import analyze, build_report, default_out_dir
from study.cli import main


@pytest.fixture(scope="module")
def report(study_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    path = build_report(study_dir, out, evaluate=False)
    return path, path.read_text(encoding="utf-8")


def _first_screen(text: str) -> str:
    return text[: text.index("<h2>")]


def test_files(report):
    path, _ = report
    out = path.parent
    assert path.name == "report.html"
    for name in ("ratings", "task_metrics", "trajectories", "confusion"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 5000
        assert (out / "figures" / f"{name}.svg").read_text().lstrip().startswith("<?xml")
    for name in ("ratings_per_participant", "ratings_summary", "raw_tlx_per_participant", "ratings_friedman",
                 "ratings_wilcoxon", "task_metrics_per_run", "task_metrics_summary", "task_friedman",
                 "task_wilcoxon", "classification_per_participant", "classification_confusion", "participants",
                 "position_summary", "position_friedman", "position_balance"):
        assert (out / "tables" / f"{name}.csv").exists(), name
    assert (out / "figures" / "ratings_participants.png").stat().st_size > 5000
    assert sorted(p.name for p in (out / "figures" / "timelines").glob("*.png")) == [
        f"sub-P0{i}.png" for i in range(1, 5)]


def test_report_sections_for_reviewers(report):
    _, text = report
    ratings = text[text.index("<h2>Questionnaire ratings</h2>"): text.index("<h2>Task metrics</h2>")]
    assert ratings.index('alt="Questionnaire ratings') < ratings.index('alt="Every participant')  # Fig. 5 first
    order = text[text.index("<h2>Order (position) effects</h2>"): text.index("<h2>Intent classification</h2>")]
    assert "The design is not balanced" in order  # 4 participants over 6 orders
    timelines = text[text.index("<h2>Per-run timelines</h2>"):]
    assert timelines.startswith("<h2>Per-run timelines</h2><details><summary>")  # folded
    assert timelines.count('<img alt="sub-P0') == 4


def test_tables_trace_to_participants(report):
    out = report[0].parent / "tables"
    per = pd.read_csv(out / "ratings_per_participant.csv")
    summary = pd.read_csv(out / "ratings_summary.csv").set_index(["item", "condition"])
    # the summary's mean is the mean of the per-participant scores listed beside it
    mine = per[(per["item"] == "mental") & (per["condition"] == "voice")]
    assert mine["value"].tolist() == [6, 7, 5, 8]
    assert mine["score"].mean() == pytest.approx(summary.loc[("mental", "voice"), "mean"]) == pytest.approx(4.5)
    friedman = pd.read_csv(out / "ratings_friedman.csv").set_index("metric")
    assert friedman.loc["mental", "statistic"] == pytest.approx(5.733333333)
    assert "raw_tlx" in friedman.index
    runs = pd.read_csv(out / "task_metrics_per_run.csv")
    assert len(runs) == 12 and runs["participant_id"].nunique() == 4
    conf = pd.read_csv(out / "classification_confusion.csv")
    assert conf.iloc[:, 1:].to_numpy().sum() == 4 * 200


def test_first_screen_states_kind_n_and_hash(report, study_dir):
    _, text = report
    first = _first_screen(text)
    study = load_study(study_dir)
    assert "SIMULATED DATA" in first
    assert "<strong>4</strong> in participants.tsv" in first
    assert study.protocol_sha256 in first and "matches" in first
    # with 4 participants no Holm-corrected pair can reach 0.05: 3 * 2 / 2**4 = 0.375
    assert "no pairwise Wilcoxon test can reach p &lt; 0.05" in first and "0.3750" in first


def test_self_contained(report):
    _, text = report
    assert not re.search(r"""(src|href)=["']?(https?:|//|file:)""", text)
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', text)
    assert len(images) == 5 + 4  # ratings, paired ratings, task metrics, trajectories, confusion; 4 timelines
    assert all(base64.b64decode(i)[:4] == b"\x89PNG" for i in images)
    assert "<script" not in text


def test_caveat_next_to_each_results_table(report):
    _, text = report
    # once on the first screen, then beside the rating tests and the task tests
    assert text.count('class="caveat"') == 3


def test_real_data_and_hash_mismatch(fresh_study):
    for name in ("participants.tsv",):
        p = fresh_study / name
        p.write_text(p.read_text().replace("\ttrue", "\tfalse"))
    for p in fresh_study.glob("sub-*/cond-*/*_ratings.tsv"):
        p.write_text(p.read_text().replace("\ttrue", "\tfalse"))
    desc = fresh_study / "dataset_description.json"
    desc.write_text(desc.read_text().replace('"simulated": true', '"simulated": false'))
    with (fresh_study / "protocol.toml").open("a") as f:
        f.write("# changed\n")
    study = load_study(fresh_study)
    first = _first_screen(render_report(analyze(study, evaluate=False), []))
    assert "REAL DATA" in first and "SIMULATED" not in first
    assert "MISMATCH" in first and study.protocol_sha256 in first and study.recorded_sha256 in first


def test_interview_notes_are_shown(fresh_study):
    (fresh_study / "sub-P02" / "sub-P02_interview.txt").write_text("Liked the <handle>.\n")
    study = load_study(fresh_study)
    assert study.interviews == {"sub-P02": "Liked the <handle>.\n"}
    text = render_report(analyze(study, evaluate=False), [])
    assert "Liked the &lt;handle&gt;." in text


def test_cli_default_out_dir(fresh_study, capsys):
    assert main(["analyze", str(fresh_study), "--no-evaluate"]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed == str(default_out_dir(fresh_study) / "report.html")
    assert (fresh_study / "derivatives" / "report" / "report.html").exists()


def test_cli_bad_folder(tmp_path, capsys):
    assert main(["analyze", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert "tacnav analyze: error:" in err and "does not exist" in err


def test_timeout_run_and_missing_ratings(fresh_study):
    events = fresh_study / "sub-P02" / "cond-tactile" / "sub-P02_cond-tactile_events.jsonl"
    lines = [ln for ln in events.read_text().splitlines() if '"returned"' not in ln]
    lines.append('{"t_mono": 1300.0, "t_wall": "2026-12-12T12:05:00Z", "kind": "trial_end", "reason": "timeout"}')
    events.write_text("\n".join(lines) + "\n")
    (fresh_study / "sub-P04" / "cond-voice" / "sub-P04_cond-voice_ratings.tsv").unlink()
    study = load_study(fresh_study)
    assert any("sub-P04 voice: no ratings file" in n for n in study.notes)
    result = analyze(study, evaluate=False)
    runs = result.tables["task_metrics_per_run"].set_index(["participant_id", "condition"])
    assert runs.loc[("sub-P02", "tactile"), "end_reason"] == "timeout"
    assert pd.isna(runs.loc[("sub-P02", "tactile"), "time_total_s"])
    friedman = {r.metric: r for r in result.friedman["task"]}
    assert friedman["time_total_s"].n == 3 and friedman["path_length_m"].n == 4
    assert result.n_complete == 3
    summary = result.tables["ratings_summary"].set_index(["item", "condition"])
    assert summary.loc[("mental", "voice"), "n"] == 3
    text = render_report(result, [])
    assert "3 rated all 3 conditions" in text and "n = 3" in text


def test_a_withdrawn_participant_is_left_out_and_said_so(fresh_study):
    from synthetic_study import mark_withdrawn

    mark_withdrawn(fresh_study, "sub-P02")
    text = build_report(fresh_study, fresh_study / "out", evaluate=False).read_text(encoding="utf-8")
    first = _first_screen(text)
    assert "<strong>3</strong> analysed of 4 in participants.tsv (1 withdrawn, left out)" in first
    assert "sub-P02 withdrew (2026-01-01T00:00:00Z): left out of the analysis" in first
    per = pd.read_csv(fresh_study / "out" / "tables" / "ratings_per_participant.csv")
    assert "sub-P02" not in set(per["participant_id"])
    listed = pd.read_csv(fresh_study / "out" / "tables" / "participants.csv")
    assert listed.set_index("participant_id").loc["sub-P02", "status"] == "withdrawn"  # still listed, as read
