"""No simulated part in a real session by accident: --sensor required unless --dry-run, and a dry
run is marked dry-run and simulated everywhere it is recorded."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from study.cli import main
from study.errors import UsageError
from study.run_mode import default_out, run_mode
from study.storage import read_events, read_participants

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


def test_run_mode_rules() -> None:
    with pytest.raises(UsageError, match=r"--sensor is required: the tactile sensor's port, .*: add --dry-run\)"):
        run_mode(dry_run=False, robot="dds", sensor=None)
    with pytest.raises(UsageError, match=r"--sensor sim: a real session has no simulated part; add --dry-run"):
        run_mode(dry_run=False, robot="dds", sensor="sim")
    with pytest.raises(UsageError, match=r"--robot sim: a real session has no simulated part"):
        run_mode(dry_run=False, robot="sim", sensor="/dev/ttyACM0")
    real = run_mode(dry_run=False, robot="dds", sensor="/dev/ttyACM0")
    assert (real.simulated, real.dry_run, real.simulated_components) == (False, False, ())
    dry = run_mode(dry_run=True, robot="dds", sensor=None)
    assert (dry.sensor, dry.simulated, dry.simulated_components) == ("sim", True, ("sensor",))
    stand_ins = run_mode(dry_run=True, robot="dds", sensor="socket://127.0.0.1:7000")
    assert stand_ins.simulated and stand_ins.simulated_components == ()  # a dry run on stand-ins is still one
    person = run_mode(dry_run=False, robot="sim", sensor=None, simulate_participant=True)
    assert person.dry_run and person.simulated_components == ("robot", "sensor", "participant")
    assert default_out("tacnav-pilot", real) == Path("data/tacnav-pilot")
    assert default_out("tacnav-pilot", dry) == Path("data/tacnav-pilot-dry-run")


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ([], "--sensor is required"),
        (["--sensor", "sim"], "--sensor sim: a real session has no simulated part"),
    ],
)
def test_a_real_session_without_a_sensor_is_refused_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    code = main(["session", "--protocol", str(PILOT), "--participant", "P01", "--robot", "dds",
                 "--out", str(tmp_path / "s"), *extra])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "s").exists()


def test_calibrate_needs_a_sensor_too(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate", "--participant", "P01", "--out", str(tmp_path / "s")]) == 2
    assert "--sensor is required" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


def _small(tmp_path: Path) -> Path:
    text = PILOT.read_text().replace("samples_per_intent = 40", "samples_per_intent = 8")
    text = text.replace("cv_folds = 5 ", "cv_folds = 4 ").replace("timeout_s = 300.0", "timeout_s = 15.0")
    text = text.replace('conditions = ["voice", "joystick", "tactile"]', 'conditions = ["tactile"]')
    start = text.index("[conditions.joystick]")
    end = text.index("[task]")
    out = tmp_path / "small.toml"
    out.write_text(text[:start] + text[end:])
    return out


def test_a_dry_run_is_marked_dry_run_and_simulated_everywhere(tmp_path: Path) -> None:
    out = tmp_path / "dry"
    assert main(["session", "--protocol", str(_small(tmp_path)), "--participant", "DRY01", "--robot", "sim",
                 "--simulate-participant", "--dry-run", "--pace", "0", "--out", str(out)]) == 0
    assert json.loads((out / "dataset_description.json").read_text())["simulated"] is True
    [row] = read_participants(out / "participants.tsv")
    assert row.simulated and row.dry_run
    assert "dry_run" in (out / "participants.tsv").read_text().splitlines()[0].split("\t")
    session = json.loads((out / "sub-DRY01" / "session.json").read_text())
    assert session["dry_run"] is True and session["simulated"] is True and session["state"] == "done"
    report = json.loads((out / "sub-DRY01" / "calib" / "sub-DRY01_calib-report.json").read_text())
    assert report["dry_run"] is True and report["simulated"] is True
    starts = [
        e for f in out.glob("sub-DRY01/cond-*/*_events.jsonl") for e in read_events(f) if e["kind"] == "trial_start"
    ]
    assert starts and all(e["dry_run"] is True and e["simulated"] is True for e in starts)
    from analysis.html import render_report
    from analysis.loading import load_study
    from analysis.report import analyze

    study = load_study(out)
    assert study.dry_run_ids == ["sub-DRY01"]
    html = render_report(analyze(study, evaluate=False), [])
    first = html[: html.index("</header>")]
    assert "SIMULATED DATA" in first and "DRY RUN: 1 participant(s) (sub-DRY01)" in first


def test_a_dry_run_with_a_person_marks_the_live_environment(tmp_path: Path) -> None:
    """``--dry-run`` with a person at the real screens (no simulated participant) reaches the live environment.

    The environment is what marks the calibration report and every trial_start: a session that
    dropped the flag on the way would record a dry run on stand-ins as a real session.
    """
    from study.cli import build_parser
    from study.commands.session import _environment
    from study.live_env import LiveEnvironment
    from study.protocol import load_protocol

    args = build_parser().parse_args(["session", "--protocol", str(PILOT), "--participant", "P01", "--robot", "dds",
                                      "--sensor", "socket://127.0.0.1:7000", "--dry-run", "--out", str(tmp_path)])
    mode = run_mode(dry_run=args.dry_run, robot=args.robot, sensor=args.sensor)
    env = _environment(args, load_protocol(PILOT), mode, 0, sim_env=False, scripted={})
    assert isinstance(env, LiveEnvironment)  # nothing simulated: only the flag says it is a dry run
    assert env.dry_run and env.simulated and env.simulated_components == ()
