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
def demo(demo_study: Path) -> Path:
    """The session's ``tacnav demo --participants 6 --seed 3`` (tests/conftest.py)."""
    return demo_study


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


def _bag_topics(bag: Path) -> dict[str, tuple[str, int]]:
    """topic -> (schema name, message count) of a bag, as the mcap library reads its summary."""
    (mcap_file,) = bag.glob("*.mcap")
    with mcap_file.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    return {c.topic: (summary.schemas[c.schema_id].name, summary.statistics.channel_message_counts.get(cid, 0))
            for cid, c in summary.channels.items()}


def test_bags_hold_what_foxglove_shows(demo: Path) -> None:
    tactile = _bag_topics(demo / "sub-S01" / "cond-tactile" / "sub-S01_cond-tactile_bag")
    joystick = _bag_topics(demo / "sub-S01" / "cond-joystick" / "sub-S01_cond-joystick_bag")
    assert tactile["/tf_static"] == ("tf2_msgs/msg/TFMessage", 1)
    assert tactile["/tacnav/room"] == ("visualization_msgs/msg/MarkerArray", 1)
    assert tactile["/tf"][1] == tactile["/odom"][1] > 100  # odom -> base_link with every odometry sample
    assert tactile["/tacnav/tactile/image"] == ("sensor_msgs/msg/Image", tactile["/tacnav/tactile"][1])
    assert tactile["/joy"][1] == 0 and joystick["/joy"][0] == "sensor_msgs/msg/Joy" and joystick["/joy"][1] > 0
    assert tactile["/mode"][1] == tactile["/is_runstopped"][1] == 0  # the sim link has no driver to report them


def test_the_foxglove_layout_names_only_what_the_bags_hold(demo: Path) -> None:
    ts = get_typestore(Stores.ROS2_HUMBLE)
    layout = json.loads((Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json").read_text())
    topics = _bag_topics(demo / "sub-S01" / "cond-tactile" / "sub-S01_cond-tactile_bag")
    panels = layout["configById"]
    assert {name.split("!")[0] for name in panels} == {"3D", "Image", "Plot", "StateTransitions"}
    paths = [p["value"] for cfg in panels.values() for p in cfg.get("paths", [])]
    paths.append(panels["Image!tacnav-tactile"]["imageMode"]["imageTopic"])
    paths += list(panels["3D!tacnav-room"]["topics"])
    for path in paths:
        topic, *fields = path.split(".")
        assert topic in topics, path
        fields_of = ts.fielddefs[topics[topic][0]][1]  # walk the message definition: each field exists
        for name in fields:
            (kind,) = [f[1] for f in fields_of if f[0] == name]
            fields_of = ts.fielddefs[kind[1]][1] if kind[0] == 2 else []  # 2: a nested message


def test_every_trial_recorded_its_lsl_clock_offset(demo: Path) -> None:
    for path in sorted(demo.glob("sub-*/cond-*/*_events.jsonl")):
        events = read_events(path)
        (clock,) = [e for e in events if e["kind"] == "lsl_clock"]
        pid, cond = path.parent.parent.name, path.parent.name.removeprefix("cond-")
        assert clock["streams"]["TacNav-Command"] == f"tacnav/tacnav-pilot/{pid}/{cond}/command"
        assert isinstance(clock["lsl_minus_trial_s"], float) and isinstance(clock["wall_minus_lsl_s"], float)
        assert events[0]["kind"] == "trial_start" and events[1] is clock  # logged right after the start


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
