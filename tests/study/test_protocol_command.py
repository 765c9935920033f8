"""``tacnav protocol check FILE``: resolved values with defaults marked; exit 3 on any problem."""

from __future__ import annotations

from pathlib import Path

import pytest

from study.cli import main

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


def test_check_prints_every_resolved_value(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["protocol", "check", str(PILOT)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].startswith(f"protocol {PILOT} (sha256 ")
    assert lines[-1] == "ok: no problems"
    for header in ("[study]", "[calibration]", "[task]", "[questionnaire]", "[questionnaire.items[5]]", "[safety]",
                   "[room]", "[conditions.voice]", "[conditions.joystick]", "[conditions.tactile]", "[robot]"):
        assert header in lines, header
    assert "  watchdog_s         = 0.3" in lines
    assert any(line.startswith("  min_margin_move") and line.endswith("= 10.0") for line in lines), out
    assert any(line.startswith("  device ") and line.endswith("(none)  (default)") for line in lines), out


def test_check_marks_a_key_left_out_with_the_default_in_force(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    text = PILOT.read_text()
    without = tmp_path / "without-margin.toml"
    without.write_text("\n".join(line for line in text.splitlines() if not line.startswith("min_margin_move")))
    assert main(["protocol", "check", str(without)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(line.startswith("  min_margin_move") and line.endswith("= 10.0  (default)") for line in lines), lines


def test_check_lists_every_problem_and_exits_3(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    text = PILOT.read_text().replace("watchdog_s = 0.3 ", "watchdog_secs = 0.3 ").replace(
        "max_linear = 0.15 ", "max_linear = 1.5 ")
    bad.write_text(text)
    assert main(["protocol", "check", str(bad)]) == 3
    captured = capsys.readouterr()
    assert "ok: no problems" not in captured.out
    assert "  max_linear       = 1.5" in captured.out  # what was read, even though it is refused
    problems = [line for line in captured.err.splitlines() if line.startswith("problem: ")]
    assert f"problem: {bad}: [safety] has unknown key 'watchdog_secs' (did you mean 'watchdog_s'?)" in problems[0]
    assert any("[conditions.tactile].max_linear = 1.5: expected at most [robot].max_linear = 0.3 m/s" in p
               for p in problems), problems


def test_check_of_a_file_that_is_not_toml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "x.toml"
    bad.write_text("[study\n")
    assert main(["protocol", "check", str(bad)]) == 3
    assert "not a valid TOML file" in capsys.readouterr().err
