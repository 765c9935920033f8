"""Writer of a small, hand-made study folder, as ``study/`` would write it.

Real files throughout: TSV, JSON, JSONL, CSV, NPZ and a real ROS 2 bag (MCAP
storage) written with rosbags. The trajectories are straight-line drives
through the pilot room at a fixed speed, so path lengths, times and room
clearances are known in closed form (see ``RunSpec``).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PROTOCOL = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"
CONDITIONS = ("voice", "joystick", "tactile")
ITEMS = ("mental", "physical", "temporal", "performance", "frustration", "intuitiveness")
T0 = 1000.0  # s, trial clock at trial start
DT = 0.2  # s, odometry / command period of the fixture
PICKUP_S = 8.0
START_YAW = 3.14159265  # [room] start of protocols/pilot.toml

# Raw ratings (1..10) per participant, item and condition (voice, joystick, tactile).
# "mental" is the hand-computed example of test_ratings/test_statistics.
RATINGS: dict[str, dict[str, tuple[int, int, int]]] = {
    "sub-P01": {"mental": (6, 4, 2), "physical": (5, 7, 2), "temporal": (4, 3, 4),
                "performance": (6, 7, 9), "frustration": (6, 5, 2), "intuitiveness": (5, 6, 9)},
    "sub-P02": {"mental": (7, 5, 3), "physical": (4, 8, 3), "temporal": (5, 2, 3),
                "performance": (5, 8, 8), "frustration": (7, 6, 3), "intuitiveness": (4, 7, 8)},
    "sub-P03": {"mental": (5, 6, 2), "physical": (3, 6, 1), "temporal": (6, 4, 4),
                "performance": (7, 6, 9), "frustration": (5, 7, 2), "intuitiveness": (6, 5, 10)},
    "sub-P04": {"mental": (8, 3, 3), "physical": (5, 9, 2), "temporal": (5, 3, 5),
                "performance": (4, 9, 8), "frustration": (8, 4, 1), "intuitiveness": (3, 8, 9)},
}
ORDERS = ("voice,joystick,tactile", "joystick,tactile,voice", "tactile,voice,joystick", "voice,tactile,joystick")


@dataclass(frozen=True)
class RunSpec:
    """One fixture run: drive the outbound waypoints at ``speed``, pick up, drive back.

    The path is start (6.2, 1.0) -> (4.2, y) -> (2.8, y) -> table stop
    (1.4, 1.2) and back the same way, ``y = passage_y``; ``pause_s`` is a stop
    (zero command) at (4.2, y) on the way out.
    """

    speed: float = 0.25
    passage_y: float = 2.25
    pause_s: float = 0.0
    finished: bool = True


RUNS: dict[tuple[str, str], RunSpec] = {
    ("sub-P01", "voice"): RunSpec(speed=0.2, pause_s=3.0),
    ("sub-P02", "joystick"): RunSpec(passage_y=2.0),  # brushes the lower passage wall: near miss
    ("sub-P03", "voice"): RunSpec(passage_y=1.9, speed=0.2),  # footprint overlaps the wall: collision
    ("sub-P04", "tactile"): RunSpec(speed=0.3),
}


def waypoints(spec: RunSpec) -> list[tuple[float, float]]:
    """Outbound waypoints, m."""
    y = spec.passage_y
    return [(6.2, 1.0), (4.2, y), (2.8, y), (1.4, 1.2)]


def path_length(points: list[tuple[float, float]]) -> float:
    """Polyline length, m."""
    return sum(math.dist(p, q) for p, q in zip(points, points[1:], strict=False))


def _drive(points, speed, t, pause_at=None, pause_s=0.0):
    """Samples (t, x, y, yaw, v) along a polyline at constant speed, DT apart."""
    out = []
    for i, (p, q) in enumerate(zip(points, points[1:], strict=False)):
        yaw = math.atan2(q[1] - p[1], q[0] - p[0])
        steps = max(1, round(math.dist(p, q) / (speed * DT)))
        for s in range(steps):
            f = s / steps
            out.append((t, p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]), yaw, math.dist(p, q) / (steps * DT)))
            t += DT
        if pause_at is not None and i == pause_at:
            for _ in range(round(pause_s / DT)):
                out.append((t, q[0], q[1], yaw, 0.0))
                t += DT
    return out, t


def simulate(spec: RunSpec):
    """Odometry samples and phase times of a run.

    Returns
    -------
    samples : list of (t, x, y, yaw, v)
    phases : dict name -> t
    """
    pts = waypoints(spec)
    out, t = _drive(pts, spec.speed, T0, pause_at=0 if spec.pause_s else None, pause_s=spec.pause_s)
    phases = {"start": T0, "reached_table": t}
    yaw = out[-1][3]
    for _ in range(round(PICKUP_S / DT)):
        out.append((t, pts[-1][0], pts[-1][1], yaw, 0.0))
        t += DT
    phases["picked_bottle"] = t
    back, t = _drive(pts[::-1], spec.speed, t)
    out += back
    out.append((t, pts[0][0], pts[0][1], back[-1][3], 0.0))
    phases["returned"] = t
    # the robot stands at the room's start pose, facing the table, when the trial starts
    out[0] = (*out[0][:3], START_YAW, out[0][4])
    return out, phases


def _write_bag(path: Path, samples, intents, offset: int = 0) -> None:
    """``offset``: the trial's clock_offset_ns (0: a bag from before the ROS-time stamps)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    with Writer(path, version=9 if offset == 0 else 8, storage_plugin=StoragePlugin.MCAP) as writer:
        c_odom = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        c_cmd = writer.add_connection("/stretch/cmd_vel", "geometry_msgs/msg/Twist", typestore=ts)
        c_int = writer.add_connection("/tacnav/intent", "std_msgs/msg/String", typestore=ts)
        c_tac = writer.add_connection("/tacnav/tactile", "std_msgs/msg/Float32MultiArray", typestore=ts)
        cov = np.zeros(36)
        for i, (t, x, y, yaw, v) in enumerate(samples):
            ns = round(t * 1e9) + offset
            prev_yaw = samples[i - 1][3] if i else yaw
            w = math.remainder(yaw - prev_yaw, math.tau) / DT
            stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
            odom = T["nav_msgs/msg/Odometry"](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="odom"),
                child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=T["geometry_msgs/msg/Pose"](
                        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                        orientation=T["geometry_msgs/msg/Quaternion"](
                            x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
                        ),
                    ),
                    covariance=cov,
                ),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](
                        linear=T["geometry_msgs/msg/Vector3"](x=v, y=0.0, z=0.0),
                        angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=w),
                    ),
                    covariance=cov,
                ),
            )
            writer.write(c_odom, ns, ts.serialize_cdr(odom, odom.__msgtype__))
            twist = T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=v, y=0.0, z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            )
            writer.write(c_cmd, ns, ts.serialize_cdr(twist, twist.__msgtype__))
        for t, name in intents:
            msg = T["std_msgs/msg/String"](data=name)
            writer.write(c_int, round(t * 1e9) + offset, ts.serialize_cdr(msg, msg.__msgtype__))
        layout = T["std_msgs/msg/MultiArrayLayout"](
            dim=[T["std_msgs/msg/MultiArrayDimension"](label="rows", size=11, stride=55),
                 T["std_msgs/msg/MultiArrayDimension"](label="cols", size=5, stride=5)],
            data_offset=0,
        )
        frame = T["std_msgs/msg/Float32MultiArray"](layout=layout, data=np.zeros(55, dtype=np.float32))
        writer.write(c_tac, round(samples[0][0] * 1e9) + offset, ts.serialize_cdr(frame, frame.__msgtype__))


def _event(t: float, kind: str, **fields) -> str:
    return json.dumps({"t_mono": t, "t_wall": "2026-12-12T12:00:00Z", "kind": kind, **fields})


def write_run(folder: Path, pid: str, condition: str, spec: RunSpec, simulated: bool,
              clock_offset_ns: int | None = None) -> None:
    """Write one condition folder: events, bag, trajectory, ratings.

    ``clock_offset_ns``: write it as the study does since the one time base
    (bag in ROS time, ``t_wall`` in the trajectory); None: the older format.
    """
    folder.mkdir(parents=True)
    stem = f"{pid}_cond-{condition}"
    samples, phases = simulate(spec)
    time_base = {} if clock_offset_ns is None else {"clock": "simulated", "clock_offset_ns": clock_offset_ns}
    lines = [_event(T0, "trial_start", condition=condition, participant_id=pid, simulated=simulated, **time_base)]
    phase_iter = iter(sorted(phases.items(), key=lambda kv: kv[1]))
    next_phase = next(phase_iter)
    for t, _x, _y, _yaw, v in samples:
        while next_phase and next_phase[1] <= t + 1e-9:
            lines.append(_event(next_phase[1], "phase", name=next_phase[0], source="room"))
            next_phase = next(phase_iter, None)
        lines.append(_event(t, "command", linear=v, angular=0.0, source=condition))
        if not spec.finished and t > phases["reached_table"]:
            break
    if spec.passage_y < 2.1 and spec.finished:
        lines.append(_event(samples[10][0], "near_miss", x=3.5, y=spec.passage_y, clearance=0.03))
    if spec.finished:
        lines.append(_event(phases["returned"], "trial_end", reason="returned"))
    (folder / f"{stem}_events.jsonl").write_text("\n".join(lines) + "\n")
    _write_bag(folder / f"{stem}_bag", samples, [(T0, "neutral"), (T0 + 1.0, "speed_up")], clock_offset_ns or 0)
    new = clock_offset_ns is not None
    rows = ["t," + ("t_wall," if new else "") + "x,y,yaw,linear,angular,cmd_linear,cmd_angular,intent,phase"]
    for t, x, y, yaw, v in samples:
        phase = max((n for n, pt in phases.items() if pt <= t + 1e-9), key=lambda n: phases[n])
        wall = f"{(round(t * 1e9) + clock_offset_ns) / 1e9:.6f}," if new else ""
        rows.append(f"{t!r},{wall}{x:.4f},{y:.4f},{yaw:.4f},{v:.4f},0.0,{v:.4f},0.0,neutral,{phase}")
    (folder / f"{stem}_trajectory.csv").write_text("\n".join(rows) + "\n")
    if spec.finished:
        ratings = ["participant_id\tcondition\titem\tvalue\tsimulated"]
        i = CONDITIONS.index(condition)
        for item in ITEMS:
            ratings.append(f"{pid}\t{condition}\t{item}\t{RATINGS[pid][item][i]}\t{str(simulated).lower()}")
        (folder / f"{stem}_ratings.tsv").write_text("\n".join(ratings) + "\n")


CONFUSION = [  # rows true, columns predicted, 40 windows per intent
    [36, 2, 1, 0, 1],
    [1, 37, 1, 0, 1],
    [2, 1, 35, 1, 1],
    [0, 0, 1, 38, 1],
    [1, 1, 0, 2, 36],
]


def write_calibration(folder: Path, pid: str, index: int, simulated: bool) -> None:
    """Calibration windows (small random data with a per-intent blob) and report."""
    folder.mkdir(parents=True)
    rng = np.random.default_rng(index)
    y = np.repeat(np.arange(5, dtype=np.int64), 40)
    X = rng.random((200, 45, 11, 5), dtype=np.float32) * 0.1
    for label in range(5):
        X[y == label, :, 2 * label : 2 * label + 3, :] += 1.0
    np.savez(folder / f"{pid}_calib-windows.npz", X=X, y=y, t_start=np.arange(200, dtype=np.float64) * 2.0)
    confusion = np.array(CONFUSION)
    confusion[0, 0] -= index  # participant k misreads k more turn_left windows as turn_right
    confusion[0, 1] += index
    report = {
        "cv_accuracy": float(np.trace(confusion) / confusion.sum()),
        "confusion": confusion.tolist(),
        "hyperparameters": {"C": 10.0, "gamma": 0.1, "delta": 1},
        "grip_threshold": 0.05,
        "dead_taxels": [],
        "simulated": simulated,
    }
    (folder / f"{pid}_calib-report.json").write_text(json.dumps(report))


def write_study(root: Path, *, simulated: bool = True, runs: dict | None = None,
                clock_offset_ns: int | None = None) -> Path:
    """Write the whole fixture study under ``root`` and return ``root`` (older format unless ``clock_offset_ns``)."""
    runs = RUNS if runs is None else runs
    root.mkdir(parents=True, exist_ok=True)
    protocol = PROTOCOL.read_bytes()
    (root / "protocol.toml").write_bytes(protocol)
    (root / "dataset_description.json").write_text(json.dumps({
        "name": "fixture-study",
        "simulated": simulated,
        "protocol_file": "protocols/pilot.toml",
        "protocol_sha256": hashlib.sha256(protocol).hexdigest(),
        "tacnav_version": "0.1.0",
        "created_wall": "2026-12-12T12:00:00Z",
    }))
    lines = ["participant_id\torder_index\tcondition_order\tsimulated"]
    for index, pid in enumerate(RATINGS):
        lines.append(f"{pid}\t{index}\t{ORDERS[index]}\t{str(simulated).lower()}")
        sub = root / pid
        write_calibration(sub / "calib", pid, index, simulated)
        (sub / f"{pid}_events.jsonl").write_text(
            _event(0.0, "state", **{"from": "idle", "to": "calibrating", "event": "begin"}) + "\n"
        )
        for condition in CONDITIONS:
            write_run(sub / f"cond-{condition}", pid, condition, runs.get((pid, condition), RunSpec()), simulated,
                      clock_offset_ns)
    (root / "participants.tsv").write_text("\n".join(lines) + "\n")
    return root


def mark_withdrawn(root: Path, pid: str, when: str = "2026-01-01T00:00:00Z") -> None:
    """Mark ``pid`` withdrawn in ``participants.tsv`` as ``tacnav participant withdraw`` does (status columns)."""
    path = root / "participants.tsv"
    lines = path.read_text().splitlines()
    out = ["\t".join([lines[0], "status", "withdrawn_wall"])]
    for line in lines[1:]:
        status = "withdrawn" if line.startswith(pid + "\t") else "active"
        out.append("\t".join([line, status, when if status == "withdrawn" else ""]))
    path.write_text("\n".join(out) + "\n")
