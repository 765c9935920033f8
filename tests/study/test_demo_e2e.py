"""End to end: `tacnav demo --participants 6` into tmp_path, then check what it wrote."""

from __future__ import annotations

import csv
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

from study.cli import main
from study.storage import read_events

CONDITIONS = ("voice", "joystick", "tactile")
ITEMS = ("mental", "physical", "temporal", "performance", "frustration", "intuitiveness")


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("demo") / "study"
    assert main(["demo", "--participants", "6", "--seed", "3", "--out", str(out)]) == 0
    return out


def test_layout_and_description(demo: Path) -> None:
    desc = json.loads((demo / "dataset_description.json").read_text())
    assert desc["simulated"] is True and len(desc["protocol_sha256"]) == 64
    assert (demo / "protocol.toml").exists()
    for i in range(1, 7):
        sub = demo / f"sub-S{i:02d}"
        assert json.loads((sub / "session.json").read_text())["state"] == "done"
        for name in ("windows.npz", "model.skops", "report.json"):
            assert (sub / "calib" / f"sub-S{i:02d}_calib-{name}").exists()
        for cond in CONDITIONS:
            folder = sub / f"cond-{cond}"
            stem = f"sub-S{i:02d}_cond-{cond}"
            for name in ("events.jsonl", "trajectory.csv", "ratings.tsv"):
                assert (folder / f"{stem}_{name}").exists()
            assert (folder / f"{stem}_bag" / "metadata.yaml").exists()


def test_counterbalancing(demo: Path) -> None:
    with (demo / "participants.tsv").open() as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    assert [r["participant_id"] for r in rows] == [f"sub-S{i:02d}" for i in range(1, 7)]
    orders = [tuple(r["condition_order"].split(",")) for r in rows]
    assert sorted(orders) == sorted(itertools.permutations(CONDITIONS))
    assert all(r["simulated"] == "true" for r in rows)
    for r, order in zip(rows, orders, strict=True):  # conditions were run in that order
        starts = []
        for cond in order:
            ev = read_events(demo / r["participant_id"] / f"cond-{cond}" / f"{r['participant_id']}_cond-{cond}_events.jsonl")
            starts.append(ev[0]["t_wall"])
        assert starts == sorted(starts)


def test_calibration_windows(demo: Path) -> None:
    with np.load(demo / "sub-S01" / "calib" / "sub-S01_calib-windows.npz") as data:
        assert data["X"].shape == (200, 45, 11, 5) and data["X"].dtype == np.float32
        assert np.bincount(data["y"]).tolist() == [40] * 5
    report = json.loads((demo / "sub-S01" / "calib" / "sub-S01_calib-report.json").read_text())
    assert 0.5 < report["accuracy"] <= 1.0 and np.asarray(report["confusion"]).sum() == 40  # the held-out 20 %
    assert report["simulated"] is True


def test_bags_read_back_with_mcap(demo: Path) -> None:
    ts = get_typestore(Stores.ROS2_HUMBLE)
    for cond in CONDITIONS:
        stem = f"sub-S02_cond-{cond}"
        (mcap_file,) = (demo / "sub-S02" / f"cond-{cond}" / f"{stem}_bag").glob("*.mcap")
        counts: dict[str, int] = {}
        last: dict[str, object] = {}
        with mcap_file.open("rb") as f:
            for schema, channel, message in make_reader(f).iter_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                last[channel.topic] = ts.deserialize_cdr(message.data, schema.name)
        with (demo / "sub-S02" / f"cond-{cond}" / f"{stem}_trajectory.csv").open() as f:
            rows = list(csv.DictReader(f))
        assert counts["/stretch/cmd_vel"] == len(rows) > 100
        assert counts["/odom"] > 0.5 * len(rows)
        assert abs(last["/odom"].pose.pose.position.x) < 10.0
        if cond == "tactile":
            assert counts["/tacnav/tactile"] > len(rows)  # ~50 Hz frames vs 20 Hz ticks
            assert last["/tacnav/tactile"].data.shape == (55,)
            assert counts["/tacnav/intent"] > 10
        events = read_events(demo / "sub-S02" / f"cond-{cond}" / f"{stem}_events.jsonl")
        assert events[0]["kind"] == "trial_start" and events[-1]["kind"] == "trial_end"
        assert events[0]["simulated"] is True


def test_ratings_table(demo: Path) -> None:
    rows = []
    for path in sorted(demo.glob("sub-*/cond-*/*_ratings.tsv")):
        with path.open() as f:
            rows += list(csv.DictReader(f, delimiter="\t"))
    assert len(rows) == 6 * 3 * 6
    assert {(r["condition"], r["item"]) for r in rows} == set(itertools.product(CONDITIONS, ITEMS))
    assert all(1 <= int(r["value"]) <= 10 and r["simulated"] == "true" for r in rows)


def test_most_trials_finish(demo: Path) -> None:
    reasons = [read_events(p)[-1]["reason"] for p in demo.glob("sub-*/cond-*/*_events.jsonl")]
    assert len(reasons) == 18 and reasons.count("returned") >= 15, reasons


def test_report(demo: Path) -> None:
    pytest.importorskip("analysis.report", reason="the analysis issue's report is not installed")
    html = demo / "derivatives" / "report" / "report.html"
    assert html.exists() and "simulated" in html.read_text().lower()


def test_refuses_existing_folder(demo: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--participants", "1", "--out", str(demo)]) == 5  # a data refusal
    assert "already exists and is not empty" in capsys.readouterr().err
