"""End to end: `tacnav demo --participants 6` into tmp_path, then check what it wrote."""

from __future__ import annotations

import csv
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

from interfaces.compat import tomllib
from study.cli import main
from study.storage import read_events

# The whole simulated study runs in the first test's setup: 1.5 to 6 minutes on 2 shared cores.
# The suite's 300 s per-test timeout is a guard against hangs, not a speed check; this one is 30 min.
pytestmark = pytest.mark.timeout(1800)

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
    orders = {r["participant_id"]: r["condition_order"].split(",") for r in _participants(demo)}
    for i in range(1, 7):
        sub = demo / f"sub-S{i:02d}"
        session = json.loads((sub / "session.json").read_text())
        assert session["state"] == "done" and session["calibrated"] is True and session["simulated"] is True
        assert session["completed"] == orders[sub.name]  # every condition, in the assigned order
        assert json.loads((sub / "sim-participant.json").read_text())["simulated"] is True
        for name in ("windows.npz", "model.skops", "report.json"):
            assert (sub / "calib" / f"sub-S{i:02d}_calib-{name}").exists()
        for cond in CONDITIONS:
            folder = sub / f"cond-{cond}"
            stem = f"sub-S{i:02d}_cond-{cond}"
            for name in ("events.jsonl", "trajectory.csv", "ratings.tsv"):
                assert (folder / f"{stem}_{name}").exists()
            assert (folder / f"{stem}_bag" / "metadata.yaml").exists()
            start = read_events(folder / f"{stem}_events.jsonl")[0]
            assert start["kind"] == "trial_start" and start["simulated"] is True
            assert (start["condition"], start["participant_id"]) == (cond, f"S{i:02d}")


def _participants(demo: Path) -> list[dict[str, str]]:
    with (demo / "participants.tsv").open() as f:
        return list(csv.DictReader(f, delimiter="\t"))


def _protocol(demo: Path) -> dict:
    with (demo / "protocol.toml").open("rb") as f:
        return tomllib.load(f)


def test_counterbalancing(demo: Path) -> None:
    rows = _participants(demo)
    assert [r["participant_id"] for r in rows] == [f"sub-S{i:02d}" for i in range(1, 7)]
    orders = [tuple(r["condition_order"].split(",")) for r in rows]
    assert sorted(orders) == sorted(itertools.permutations(CONDITIONS))
    assert all(r["simulated"] == "true" for r in rows)
    for r, order in zip(rows, orders, strict=True):  # conditions were run in that order
        starts = []
        for cond in order:
            ev = read_events(
                demo / r["participant_id"] / f"cond-{cond}" / f"{r['participant_id']}_cond-{cond}_events.jsonl"
            )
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
    protocol = _protocol(demo)
    low, high = protocol["questionnaire"]["scale"]
    items = [item["key"] for item in protocol["questionnaire"]["items"]]
    assert items == list(ITEMS)
    keys = [(r["participant_id"], r["condition"], r["item"]) for r in rows]
    assert sorted(keys) == sorted(itertools.product([f"sub-S{i:02d}" for i in range(1, 7)], CONDITIONS, ITEMS))
    assert all(low <= int(r["value"]) <= high and r["simulated"] == "true" for r in rows)
    assert len({r["value"] for r in rows}) > 3  # answers, not one constant


def test_most_trials_finish(demo: Path) -> None:
    reasons = [read_events(p)[-1]["reason"] for p in demo.glob("sub-*/cond-*/*_events.jsonl")]
    assert len(reasons) == 18 and reasons.count("returned") >= 15, reasons


def test_trials_end_where_their_reason_says(demo: Path) -> None:
    """A returned trial went start -> table -> bottle -> start; a timed-out one ran the protocol's timeout."""
    protocol = _protocol(demo)
    room = protocol["room"]

    def near(row: dict[str, str], point: list[float], radius: float) -> bool:
        return math.hypot(float(row["x"]) - point[0], float(row["y"]) - point[1]) <= radius

    for path in sorted(demo.glob("sub-*/cond-*/*_events.jsonl")):
        events = read_events(path)
        end = events[-1]
        with path.with_name(path.name.replace("_events.jsonl", "_trajectory.csv")).open() as f:
            rows = list(csv.DictReader(f))
        last = rows[-1]
        assert float(last["t"]) == pytest.approx(end["duration_s"]), path.name  # the table covers the trial
        phases = [e["name"] for e in events if e["kind"] == "phase"]
        if end["reason"] == "returned":
            assert phases == ["start", "reached_table", "picked_bottle", "returned"], path.name
            assert near(last, room["start"], room["start_radius"]), (path.name, last)  # back at the start
            assert any(near(r, room["table_stop"], room["table_radius"]) for r in rows if r["x"]), path.name
        else:
            assert end["reason"] == "timeout" and end["duration_s"] == pytest.approx(protocol["task"]["timeout_s"])


def test_report(demo: Path) -> None:
    pytest.importorskip("analysis.report", reason="the analysis issue's report is not installed")
    html = demo / "derivatives" / "report" / "report.html"
    assert html.exists() and "simulated" in html.read_text().lower()
    tables = demo / "derivatives" / "report" / "tables"
    with (tables / "task_metrics_per_run.csv").open() as f:
        runs = {(r["participant_id"], r["condition"]): r["end_reason"] for r in csv.DictReader(f)}
    ends = {
        (p.parents[1].name, p.parent.name.removeprefix("cond-")): read_events(p)[-1]["reason"]
        for p in demo.glob("sub-*/cond-*/*_events.jsonl")
    }
    assert runs == ends  # every run, with the end the study recorded


def test_refuses_existing_folder(demo: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--participants", "1", "--out", str(demo)]) == 5  # a data refusal
    assert "already exists and is not empty" in capsys.readouterr().err
