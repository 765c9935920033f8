"""A pilot's first participants: `tacnav demo --participants 1` and `2` end with a whole report."""

from __future__ import annotations

from pathlib import Path

import html5lib
import pandas as pd
import pytest

from study.cli import main


@pytest.mark.parametrize("n", [1, 2])
def test_demo_with_one_or_two_participants_writes_the_report(n: int, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "study"
    assert main(["demo", "--participants", str(n), "--seed", "1", "--out", str(out), "--jobs", "1"]) == 0
    report = out / "derivatives" / "report" / "report.html"
    assert f"report: {report}" in capsys.readouterr().out
    text = report.read_text(encoding="utf-8")
    html5lib.HTMLParser(strict=True).parse(text)
    assert f"<strong>{n}</strong> in participants.tsv; {n} rated all 3 conditions; {3 * n} of {3 * n} runs" in text
    for section in ("Questionnaire ratings", "Task metrics", "Trajectories", "Intent classification"):
        assert section in text
    # ratings, every participant's ratings, task metrics, trajectories, confusion, one timeline per participant
    assert text.count("data:image/png;base64,") == 5 + n
    friedman = pd.read_csv(out / "derivatives" / "report" / "tables" / "ratings_friedman.csv", dtype={"note": "string"})
    if n == 1:  # nothing to test with one participant, and the report says why
        assert friedman["note"].str.startswith("not computable: 1 participant").all()
        assert "Only 1 participant has complete within-subject data" in text
    else:  # two participants: a p where the test can be computed, else the reason
        notes = friedman["note"].fillna("")
        assert (friedman["p_exact"].isna() == notes.str.startswith("not computable: ")).all()
        assert friedman["n"].eq(2).all() and len(friedman) == 7
