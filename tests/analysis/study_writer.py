"""Small study folders written through the study layer's own writers (for property tests).

Unlike ``synthetic_study.py`` (hand-made files with closed-form answers), every
file here comes from the code a session uses: :class:`study.registry.StudyFolder`
(``dataset_description.json``, the protocol copy, ``participants.tsv`` with the
Latin-square orders), :class:`study.trial.TrialRecorder` over
:class:`study.storage.EventLog`, :class:`study.storage.TsvAppender` and
:class:`study.bag.BagRecorder` (each run's event log, trajectory CSV and MCAP
bag), the runner's ratings writer after ``protocol.questionnaire.check``, and
:func:`study.storage.atomic_write` for the calibration files, the way
``study.calibration`` saves them. Only the drive is made up: the straight-line
route of ``synthetic_study.simulate`` (thinned to 0.6 s steps) instead of a
simulated participant, so a study of seven participants is written in a few seconds.

A run can end as a session ends it (``returned``, ``timeout``, ``aborted``) or
be ``killed``: no ``trial_end`` and a bag that was never closed, which is what a
withdrawn participant's last condition looks like on disk.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from synthetic_study import CONDITIONS, PROTOCOL, T0, RunSpec, simulate

from interfaces.clock import ManualClock
from interfaces.types import INTENT_LABELS, OdometrySample, Velocity
from study.bag import BagRecorder
from study.counterbalance import condition_order
from study.protocol import Protocol, load_protocol
from study.registry import StudyFolder
from study.runner import _calibration_files, _write_ratings
from study.storage import EventLog, TsvAppender, atomic_write, make_dirs
from study.trial import TRAJECTORY_COLUMNS, TrialRecorder

ENDS = ("returned", "timeout", "aborted", "killed")
STAND_STEP_S = 2.0  # s between samples while the robot stands until a timeout
THIN = 3  # keep every third sample of the route (0.6 s apart): the files stay small and quick to write


@dataclass(frozen=True)
class RunPlan:
    """One condition of one participant.

    Attributes
    ----------
    end : str
        One of :data:`ENDS`.
    speed : float
        Driving speed, m/s.
    pause_s : float
        A stop on the way out, s.
    ratings : mapping of str to int, or None
        The questionnaire answers (all items), or None when no ratings file
        was written (the session stopped before the questionnaire). Ignored
        for a killed run.
    """

    end: str = "returned"
    speed: float = 0.25
    pause_s: float = 0.0
    ratings: Mapping[str, int] | None = None


@dataclass(frozen=True)
class ParticipantPlan:
    """One participant: the runs in their condition order (None: not run) and the calibration.

    ``windows_per_intent`` 0 means not calibrated (no ``calib/`` files).
    """

    runs: tuple[RunPlan | None, ...]
    windows_per_intent: int = 40
    interview: bool = True


def by_condition(index: int, runs: Mapping[str, RunPlan], **fields: object) -> ParticipantPlan:
    """The plan of the ``index``-th participant from runs named by condition (put in their Latin-square order)."""
    order = condition_order(CONDITIONS, index)
    return ParticipantPlan(tuple(runs.get(c) for c in order), **fields)  # type: ignore[arg-type]


def write_study(root: Path, plans: Sequence[ParticipantPlan], *, protocol: Protocol | None = None) -> Path:
    """Create a simulated study in ``root`` with one participant per plan (``S01``, ``S02``, ...)."""
    protocol = protocol or load_protocol(PROTOCOL)
    study = StudyFolder.open_or_create(root, protocol, simulated=True)
    for index, plan in enumerate(plans):
        row = study.register(f"S{index + 1:02d}", simulated=True)
        pid = row.participant_id
        if plan.windows_per_intent:
            write_calibration(study, pid, index, plan.windows_per_intent)
        for condition, run in zip(row.condition_order, plan.runs, strict=False):
            if run is not None:
                write_run(study, pid, condition, run)
        if plan.interview and all(r is not None and r.end != "killed" for r in plan.runs):
            atomic_write(study.layout.sub(pid) / f"sub-{pid}_interview.txt", f"notes of {pid}\n")
    return root


def write_calibration(study: StudyFolder, pid: str, index: int, per_intent: int) -> None:
    """Calibration windows (a per-intent blob on noise) and a report, saved as ``study.calibration`` does."""
    paths = _calibration_files(study.layout, pid)
    make_dirs(paths["windows"].parent)
    rng = np.random.default_rng(index)
    n_intents = len(INTENT_LABELS)
    y = np.repeat(np.arange(n_intents, dtype=np.int64), per_intent)
    X = rng.random((y.size, 45, 11, 5), dtype=np.float32) * 0.1
    for label in range(n_intents):
        X[y == label, :, 2 * label : 2 * label + 3, :] += 1.0
    buf = io.BytesIO()
    np.savez(buf, X=X, y=y, t_start=np.arange(y.size, dtype=np.float64) * 2.0)
    atomic_write(paths["windows"], buf.getvalue())
    confusion = np.diag(np.full(n_intents, per_intent))
    moved = min(index, per_intent)  # participant k misreads k turn_left windows as turn_right
    confusion[0, 0] -= moved
    confusion[0, 1] += moved
    report = {
        "cv_accuracy": float(np.trace(confusion) / confusion.sum()),
        "confusion": confusion.tolist(),
        "labels": [i.value for i in INTENT_LABELS],
        "method": "ck-svm",
        "n_windows": int(y.size),
        "simulated": True,
    }
    atomic_write(paths["report"], json.dumps(report, indent=2) + "\n")


def _samples(
    plan: RunPlan, timeout_s: float
) -> tuple[list[tuple[float, float, float, float, float]], dict[str, float]]:
    """Odometry samples (t, x, y, yaw, v) and phase times of a run, cut where it ended."""
    samples, phases = simulate(RunSpec(speed=plan.speed, pause_s=plan.pause_s))
    samples = samples[:-1:THIN] + samples[-1:]
    if plan.end == "returned":
        return samples, phases
    # stop half-way: before the table for a timeout or abort, on the way back when killed
    cut = phases["reached_table"] if plan.end == "killed" else phases["start"]
    cut += 0.5 * (phases["returned"] - cut) if plan.end == "killed" else 0.5 * (phases["reached_table"] - cut)
    kept = [s for s in samples if s[0] <= cut]
    if plan.end == "timeout":  # stands still until the protocol's timeout
        t, x, y, yaw, _ = kept[-1]
        while t < T0 + timeout_s:
            t = min(t + STAND_STEP_S, T0 + timeout_s)
            kept.append((t, x, y, yaw, 0.0))
    return kept, {name: t for name, t in phases.items() if t <= kept[-1][0]}


def _kill(rec: TrialRecorder) -> None:
    """Leave what a process killed right after a task boundary leaves: whole lines, a bag never closed.

    The bag's bytes at the boundary (its last chunk, no summary) are kept;
    closing it afterwards only releases the file, and ``metadata.yaml``
    (written at close) is removed again.
    """
    rec.boundary()
    mcap = next(rec.bag.path.glob("*.mcap"))
    torn = mcap.read_bytes()
    rec.close()
    mcap.write_bytes(torn)
    (rec.bag.path / "metadata.yaml").unlink()


def write_run(study: StudyFolder, pid: str, condition: str, plan: RunPlan) -> None:
    """One condition folder through a :class:`TrialRecorder`, with the events ``run_trial`` records."""
    layout = study.layout
    make_dirs(layout.cond_dir(pid, condition))
    clock = ManualClock(T0)
    rec = TrialRecorder(
        EventLog(layout.cond_file(pid, condition, "events.jsonl"), clock),
        BagRecorder(layout.cond_file(pid, condition, "bag")),
        TsvAppender(layout.cond_file(pid, condition, "trajectory.csv"), TRAJECTORY_COLUMNS),
    )
    samples, phases = _samples(plan, study.protocol.task.timeout_s)
    time_base = rec.begin(clock)  # as run_trial does: the trial's one clock offset, before anything is recorded
    rec("trial_start", condition=condition, participant_id=pid, simulated=True, **time_base.record())
    rec("phase", name="start", source="trial")
    pending = sorted((t, name) for name, t in phases.items() if name != "start")
    phase, last = "start", None
    for i, (t, x, y, yaw, v) in enumerate(samples):
        clock.advance(t - clock.now())
        while pending and pending[0][0] <= t + 1e-9:
            phase = pending.pop(0)[1]
            rec("phase", name=phase, source="room")
        w = math.remainder(yaw - samples[i - 1][3], math.tau) / max(t - samples[i - 1][0], 1e-9) if i else 0.0
        command = Velocity(v, 0.0)
        rec.bag.write_command(t, command)
        if last is None or command != last:
            rec("command", linear=command.linear, angular=command.angular, source=condition)
            last = command
        rec.bag.write_odometry(t, OdometrySample(t, x, y, yaw, v, w))
        rec.append_trajectory({"t": t, "x": x, "y": y, "yaw": yaw, "linear": v, "angular": w,
                               "cmd_linear": v, "cmd_angular": 0.0, "intent": "neutral", "phase": phase})
    if plan.end == "killed":
        _kill(rec)
        return
    rec("trial_end", reason=plan.end, duration_s=clock.now() - T0)
    rec.boundary()
    rec.close()
    if plan.ratings is not None:
        ratings = study.protocol.questionnaire.check(dict(plan.ratings))
        _write_ratings(layout.cond_file(pid, condition, "ratings.tsv"), pid, condition, ratings, True)
