"""Task metrics of the fixture runs against their closed-form values."""

from __future__ import annotations

import pytest
from synthetic_study import PICKUP_S, RUNS, RunSpec, path_length, simulate, waypoints

from analysis.loading import load_study
from analysis.task_metrics import clearance_episodes, count_commands, load_traces, phase_times, task_metrics
from interfaces.stretch.room import Room


@pytest.fixture(scope="module")
def metrics(study_dir):
    study = load_study(study_dir)
    return task_metrics(study, Room.from_mapping(study.protocol)).set_index(["participant_id", "condition"])


def test_one_row_per_run_from_the_bags(metrics):
    assert len(metrics) == 12
    assert all(s.endswith("_bag") for s in metrics["source"])
    assert set(metrics["end_reason"]) == {"returned"}


@pytest.mark.parametrize(
    "key", [("sub-P01", "voice"), ("sub-P02", "joystick"), ("sub-P04", "tactile"), ("sub-P03", "tactile")]
)
def test_times_and_path_length(metrics, key):
    spec = RUNS.get(key, RunSpec())
    _, phases = simulate(spec)
    row = metrics.loc[key]
    assert row["time_total_s"] == pytest.approx(phases["returned"] - phases["start"])
    assert row["time_pickup_s"] == pytest.approx(PICKUP_S)
    assert row["time_outbound_s"] + row["time_pickup_s"] + row["time_return_s"] == pytest.approx(row["time_total_s"])
    # out and back along the same polyline
    assert row["path_length_m"] == pytest.approx(2 * path_length(waypoints(spec)), rel=1e-6)


def test_stops_and_commands(metrics):
    # P01 voice pauses 3 s before the passage: forward, stop, forward, stop (table),
    # forward, stop (back at the start) -> 3 commands, 3 stops, 3 s stopped outside the pickup.
    p01 = metrics.loc[("sub-P01", "voice")]
    assert (p01["n_commands"], p01["n_stops"]) == (3, 3)
    assert p01["time_stopped_s"] == pytest.approx(3.0)
    other = metrics.loc[("sub-P01", "joystick")]
    assert (other["n_commands"], other["n_stops"]) == (2, 2)
    assert other["time_stopped_s"] == pytest.approx(0.0)


def test_collisions_and_near_misses_from_the_room(metrics):
    # Passage walls end at y = 1.8; the footprint is 0.33 m wide (half 0.165) and the robot
    # drives along x there: at y = 2.0 the gap is 2.0 - 0.165 - 1.8 = 0.035 m (near miss,
    # threshold 0.10), at y = 1.9 it overlaps by 1.8 - (1.9 - 0.165) = 0.065 m (collision).
    # Each happens once on the way out and once on the way back.
    near = metrics.loc[("sub-P02", "joystick")]
    assert (near["n_collisions"], near["n_near_misses"]) == (0, 2)
    assert near["min_clearance_m"] == pytest.approx(0.035, abs=1e-6)
    assert near["n_near_miss_events"] == 1  # what the fixture logged live
    hit = metrics.loc[("sub-P03", "voice")]
    assert (hit["n_collisions"], hit["n_near_misses"]) == (2, 0)
    assert hit["min_clearance_m"] == pytest.approx(-0.065, abs=1e-6)
    clean = metrics.loc[("sub-P04", "tactile")]
    assert (clean["n_collisions"], clean["n_near_misses"]) == (0, 0)
    # passage centre y = 2.25: 2.25 - 0.165 - 1.8 = 0.285 m
    assert clean["min_clearance_m"] == pytest.approx(0.285, abs=1e-6)


def test_odometry_frame_is_anchored_at_the_start(fresh_study):
    # Rewrite one bag in an odometry frame that starts at (0, 0, 0), as the sim link's does;
    # the analysis must put it back in the room.
    import math
    import shutil

    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    bag = fresh_study / "sub-P04" / "cond-tactile" / "sub-P04_cond-tactile_bag"
    tmp = bag.with_name("orig")
    shutil.move(bag, tmp)
    room = Room.from_mapping(load_study(fresh_study).protocol)
    start = room.start
    with Reader(tmp) as reader, Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=ts) for c in reader.connections}
        for conn, stamp, raw in reader.messages():
            if conn.topic == "/odom":
                msg = ts.deserialize_cdr(raw, conn.msgtype)
                p, q = msg.pose.pose.position, msg.pose.pose.orientation
                yaw = 2 * math.atan2(q.z, q.w)
                # room pose -> odometry pose relative to the room's start pose
                dx, dy = p.x - start.x, p.y - start.y
                c, s = math.cos(start.yaw), math.sin(start.yaw)
                p.x, p.y = c * dx + s * dy, -s * dx + c * dy
                q.z, q.w = math.sin((yaw - start.yaw) / 2), math.cos((yaw - start.yaw) / 2)
                raw = ts.serialize_cdr(msg, conn.msgtype)
            writer.write(conns[conn.id], stamp, raw)
    study = load_study(fresh_study)
    with Reader(bag) as reader:  # really in the odometry frame now
        conn = next(c for c in reader.connections if c.topic == "/odom")
        _, _, raw = next(reader.messages(connections=[conn]))
        assert ts.deserialize_cdr(raw, conn.msgtype).pose.pose.position.x == pytest.approx(0.0)
    traces = load_traces(study, room)
    trace = traces[("sub-P04", "tactile")]
    assert trace.source == bag.name
    first = trace.odom.iloc[0]
    assert (first["x"], first["y"], first["yaw"]) == (pytest.approx(6.2), pytest.approx(1.0), pytest.approx(start.yaw))
    metrics = task_metrics(study, room, traces).set_index(["participant_id", "condition"])
    assert metrics.loc[("sub-P04", "tactile"), "min_clearance_m"] == pytest.approx(0.285, abs=1e-6)


def test_falls_back_to_the_trajectory_csv(fresh_study):
    import shutil

    bag = fresh_study / "sub-P01" / "cond-voice" / "sub-P01_cond-voice_bag"
    shutil.rmtree(bag)
    study = load_study(fresh_study)
    m = task_metrics(study, Room.from_mapping(study.protocol)).set_index(["participant_id", "condition"])
    row = m.loc[("sub-P01", "voice")]
    assert row["source"] == "sub-P01_cond-voice_trajectory.csv"
    assert row["path_length_m"] == pytest.approx(2 * path_length(waypoints(RUNS[("sub-P01", "voice")])), rel=1e-3)


def test_count_commands():
    # forward, forward faster (same motion), left turn, stop, right turn, stop
    lin = [0.0, 0.1, 0.2, 0.0, 0.0, 0.0, 0.0]
    ang = [0.0, 0.0, 0.0, 0.3, 0.0, -0.3, 0.0]
    assert count_commands(lin, ang) == (3, 2)
    assert count_commands([], []) == (0, 0)


def test_clearance_episodes():
    c = [0.5, 0.08, 0.05, 0.3, 0.09, -0.01, 0.02, -0.02, 0.2, 0.05]
    # near miss (0.08, 0.05); close episode with two touches (-0.01, -0.02) -> 2 collisions;
    # trailing near miss (0.05)
    assert clearance_episodes(c, 0.10) == (2, 2)


def test_phase_times_fall_back_to_trial_start():
    events = [{"t_mono": 5.0, "kind": "trial_start"}, {"t_mono": 9.0, "kind": "phase", "name": "reached_table"}]
    assert phase_times(events) == {"trial_start": 5.0, "start": 5.0, "reached_table": 9.0}


def test_old_and_new_time_stamps_give_the_same_metrics(study_dir, tmp_path):
    """A folder written since the one time base (bags in ROS time, trajectory t_wall) reads as before."""
    from synthetic_study import write_study

    new_dir = write_study(tmp_path / "new", clock_offset_ns=1_765_000_000_000_000_000 - 1_000_000_000_000)
    old, new = (load_study(d) for d in (study_dir, new_dir))
    room = Room.from_mapping(old.protocol)
    a = task_metrics(old, room).set_index(["participant_id", "condition"]).sort_index()
    b = task_metrics(new, room).set_index(["participant_id", "condition"]).sort_index()
    assert list(b["source"]) == list(a["source"]) and all(s.endswith("_bag") for s in b["source"])
    numeric = a.select_dtypes("number").columns
    assert (b[numeric] - a[numeric]).abs().max().max() < 1e-6
    trace = load_traces(new, room)[("sub-P01", "voice")]
    assert trace.odom["t"].iloc[0] == pytest.approx(1000.0)  # the trial clock, not epoch seconds
