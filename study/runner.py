"""Run one participant's session through the state machine, resuming where it stopped.

:func:`run_participant` walks :class:`~study.session.Session` from its
persisted state to ``done``. The devices and screens come from an
:class:`Environment`: the simulated one (``study.sim_env``, for the demo and
dry runs) or the live one (``study.live_env``, real devices and the pygame
screens). Resuming is reading ``session.json`` back:

* ``calibrating``: an unfinished ``calib/`` is kept aside and calibration restarts;
* ``running``: the condition's folder is kept aside as ``cond-<c>.aborted-<n>``
  (its bag recovered beside it) and the condition restarts;
* ``questionnaire`` / ``interview``: the trials are on disk; only what is not
  saved yet is asked for: a condition whose ratings file (or pairwise
  comparisons file) exists is never asked again, so a kill during the
  end-of-session questionnaires loses no submitted rating and repeats none;
* finished conditions and an accepted calibration are reused as they are.
"""

from __future__ import annotations

import csv
import io
import json
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from interfaces.clock import Clock
from interfaces.events import EventSink
from study.bag import BagRecorder, recover_bag
from study.calibration import CalibrationResult, load_model
from study.devices import TrialParts
from study.errors import CalibrationError, DataRefusalError, ParticipantWithdrawnError, SessionStateError
from study.protocol import Protocol as StudyProtocol
from study.registry import StudyFolder
from study.session import Session, SessionModel, State
from study.session_log import session_log
from study.storage import EventLog, StudyLayout, atomic_write, make_dirs, read_events, wall_now
from study.timebase import TimeBase
from study.tlx_pairs import PairChoice, check_pairs, pair_sequence, write_pairs
from study.trial import StreamFactory, TrialOutcome, TrialRecorder, TrialSetup, open_trajectory, run_trial

if TYPE_CHECKING:
    from interfaces.stretch.room import Room

__all__ = ["Environment", "TrialParts", "run_participant", "trial_outcome_from_events"]

log = logging.getLogger(__name__)


class Environment(Protocol):
    """Where the participant, devices and screens come from."""

    @property
    def simulated(self) -> bool:
        """True when any part of the session is simulated (the data is marked so)."""
        ...

    @property
    def dry_run(self) -> bool:
        """True for a rehearsal (``--dry-run``): the data is marked dry-run."""
        ...

    @property
    def auto_phases(self) -> bool:
        """True when the room tells the task's phases (simulated); false when the experimenter keys them."""
        ...

    @property
    def pace(self) -> float | None:
        """None: as fast as possible; ``k``: ``k`` times faster than real time."""
        ...

    def session_clock(self) -> Clock: ...

    def trial_clock(self) -> Clock:
        """The clock of the next trial (made before the trial's log, which stamps its events with it)."""
        ...

    def calibrate(self, pid: str, study: StudyFolder, paths: dict[str, Path], sink: EventSink) -> CalibrationResult: ...

    def trial(self, condition: str, clock: Clock, sink: EventSink, calibration: CalibrationResult) -> TrialParts:
        """The trial's parts (controller, open link, feed, actor, console), on ``clock``."""
        ...

    def brief(self, condition: str, index: int, total: int) -> None: ...

    def questionnaire(self, condition: str, outcome: Mapping[str, Any]) -> dict[str, int]: ...

    def tlx_pairs(self, condition: str, pairs: Sequence[tuple[str, str]]) -> list[PairChoice]: ...

    def interview(self) -> str: ...


def trial_outcome_from_events(path: Path) -> dict[str, Any]:
    """Duration, end reason and fault / collision counts of a recorded trial."""
    events = read_events(path)
    end = next((e for e in reversed(events) if e["kind"] == "trial_end"), None)
    start = next((e for e in events if e["kind"] == "trial_start"), None)

    def count(kind: str) -> int:
        return sum(e["kind"] == kind for e in events)

    duration = end.get("duration_s") if end else None
    if duration is None and end and start:
        duration = end["t_mono"] - start["t_mono"]
    return {
        "reason": end["reason"] if end else None,
        "duration_s": duration,
        "collisions": count("collision"),
        "near_misses": count("near_miss"),
        "faults": count("fault"),
    }


def _finished(events_path: Path) -> bool:
    if not events_path.exists():
        return False
    events = read_events(events_path)
    return bool(events) and events[-1]["kind"] == "trial_end"


def _set_aside_condition(layout: StudyLayout, pid: str, condition: str) -> None:
    folder = layout.cond_dir(pid, condition)
    aside = layout.set_aside(folder)
    if aside is None:
        return
    bag = aside / layout.cond_file(pid, condition, "bag").name
    if bag.exists():
        try:
            recover_bag(bag, time_base=_time_base(aside / layout.cond_file(pid, condition, "events.jsonl").name))
        except Exception as exc:  # noqa: BLE001 - the torn original is kept either way
            log.warning("could not recover the bag of %s: %s", aside.name, exc)


def _time_base(events_path: Path) -> TimeBase | None:
    """The time base a trial recorded in its ``trial_start`` event (None before it started)."""
    if not events_path.exists():
        return None
    start = next((e for e in read_events(events_path) if e["kind"] == "trial_start"), None)
    if start is None or "clock_offset_ns" not in start:
        return None
    return TimeBase(int(start["clock_offset_ns"]), str(start.get("clock", "monotonic")))


def _write_ratings(path: Path, pid: str, condition: str, ratings: Mapping[str, int], simulated: bool) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, delimiter="\t", lineterminator="\n")
    w.writerow(["participant_id", "condition", "item", "value", "simulated"])
    for item, value in ratings.items():
        w.writerow([f"sub-{pid}", condition, item, int(value), str(simulated).lower()])
    atomic_write(path, buf.getvalue())


def _calibration_files(layout: StudyLayout, pid: str) -> dict[str, Path]:
    return {
        "windows": layout.calib_file(pid, "windows.npz"),
        "model": layout.calib_file(pid, "model.skops"),
        "report": layout.calib_file(pid, "report.json"),
        "voice_enrolment": layout.calib_file(pid, "voice-enrolment.json"),
    }


def _load_calibration(paths: dict[str, Path]) -> CalibrationResult:
    """The participant's calibration as saved: what every trial uses, in a resumed session or not.

    Raises
    ------
    CalibrationError
        If the windows or the report cannot be read (one line naming the file).
    ModelFileError
        If the model file is not a Tac-Nav classifier.
    """
    try:
        with np.load(paths["windows"]) as windows:
            X, y, t_start = windows["X"], windows["y"], windows["t_start"]  # noqa: N806
    except (OSError, ValueError, KeyError) as exc:
        raise _unreadable(paths["windows"], "the .npz of 'X', 'y' and 't_start'", exc) from exc
    try:
        report = json.loads(paths["report"].read_text())
    except (OSError, ValueError) as exc:
        raise _unreadable(paths["report"], "the JSON report", exc) from exc
    return CalibrationResult(X, y, t_start, load_model(paths["model"]), report, dict(paths))


def _unreadable(path: Path, expected: str, exc: BaseException) -> CalibrationError:
    return CalibrationError(f"calibration file {str(path)!r} cannot be read ({type(exc).__name__}): expected "
                            f"{expected} that the calibration writes; calibrate the participant again")


def run_participant(
    study: StudyFolder,
    participant_id: str,
    env: Environment,
    *,
    resume: bool = False,
    on_stage: Callable[[str, str | None], None] | None = None,
    until: State = State.DONE,
    provenance: Mapping[str, Any] | None = None,
    streams: StreamFactory | None = None,
) -> SessionModel:
    """Run (or resume) a participant's session to ``done``.

    Parameters
    ----------
    study : StudyFolder
    participant_id : str
        Registered participant (see :meth:`StudyFolder.register`).
    env : Environment
    resume : bool
        Continue from ``session.json``; without it the session must be new.
    on_stage : callable, optional
        ``on_stage(stage, condition)`` for progress display.
    until : State
        Stop when the session reaches this state (``State.BRIEFING``: only
        calibrate, as ``tacnav calibrate`` does).
    provenance : mapping, optional
        This run's provenance record (``study.provenance.collect_provenance``),
        appended to ``session.json``; default: the software, the protocol and
        what the environment simulates. The run also logs to ``sub-<ID>_session.log``.
    streams : callable, optional
        ``streams(participant_id, condition, trial_clock)`` opens live streams
        for each trial (``study.lsl.lsl_streams``: LabStreamingLayer outlets).

    Raises
    ------
    DataRefusalError
        If a new session would overwrite one on disk.
    StorageError
        If a resume finds none.
    """
    row = study.require(participant_id)
    pid = row.participant_id
    if not row.active:
        raise ParticipantWithdrawnError(
            f"participant {pid!r} withdrew ({row.withdrawn_wall}): their data is kept and their session is "
            "not continued; register a new ID for a new participant"
        )
    with session_log(study.layout.session_log(pid)):
        return _run(study, pid, env, resume=resume, notify=on_stage or (lambda stage, cond: None), until=until,
                    provenance=provenance, streams=streams)


def _run(
    study: StudyFolder,
    pid: str,
    env: Environment,
    *,
    resume: bool,
    notify: Callable[[str, str | None], None],
    until: State,
    provenance: Mapping[str, Any] | None,
    streams: StreamFactory | None,
) -> SessionModel:
    slog = EventLog(study.layout.session_events(pid), env.session_clock())
    try:
        session = _open_session(study, pid, env, resume=resume, provenance=provenance, slog=slog)
        steps = _Steps(study, pid, env, notify, streams, slog)
        while session.state is not State.DONE and session.state is not until:
            steps.take(session)
        return session.model
    finally:
        slog.close()


def _open_session(
    study: StudyFolder, pid: str, env: Environment, *, resume: bool, provenance: Mapping[str, Any] | None,
    slog: EventLog,
) -> Session:
    """The participant's session read back (``resume``) or new, with this run's provenance appended and saved."""
    session_path = study.layout.session_json(pid)
    if resume:
        model = SessionModel.read(session_path)
        log.info("resuming %s in state %s (condition %s)", pid, model.state, model.current)
        slog("resume", state=model.state, condition=model.current)
    else:
        if session_path.exists():
            raise DataRefusalError(f"participant {pid!r} already has a session: use --resume to continue it")
        model = SessionModel(pid, list(study.require(pid).condition_order), simulated=env.simulated,
                             dry_run=env.dry_run, questionnaire_when=study.protocol.questionnaire.when)
    model.provenance.append(dict(provenance) if provenance is not None else _default_provenance(study.protocol, env))
    session = Session(model, session_path, slog)
    session.save()
    return session


@dataclass
class _Steps:
    """One step of the session per call of :meth:`take`: what its state asks for, then the transition."""

    study: StudyFolder
    pid: str
    env: Environment
    notify: Callable[[str, str | None], None]
    streams: StreamFactory | None
    slog: EventLog
    calibration: CalibrationResult | None = None  # loaded from disk for the first trial of this run

    def take(self, session: Session) -> None:
        steps: dict[State, Callable[[Session], object]] = {
            State.REGISTERED: lambda s: s.send("calibrate"),
            State.CALIBRATING: self._calibrate,
            State.BRIEFING: self._brief,
            State.RUNNING: self._trial,
            State.QUESTIONNAIRE: self._rate,
            State.INTERVIEW: self._interview,
        }
        steps[session.state](session)

    def _calibrate(self, session: Session) -> None:
        layout, paths = self.study.layout, _calibration_files(self.study.layout, self.pid)
        self.notify("calibration", None)
        if paths["report"].exists() and paths["model"].exists():
            log.info("reusing the saved calibration of %s", self.pid)
        else:
            layout.set_aside(layout.calib_dir(self.pid))
            make_dirs(layout.calib_dir(self.pid))
            self.env.calibrate(self.pid, self.study, paths, self.slog)
        session.send("calibrated")

    def _brief(self, session: Session) -> None:
        cond, order = _current(session), session.model.condition_order
        self.notify("briefing", cond)
        self.env.brief(cond, order.index(cond) + 1, len(order))
        _set_aside_condition(self.study.layout, self.pid, cond)
        session.send("start_trial")

    def _trial(self, session: Session) -> None:
        layout, cond = self.study.layout, _current(session)
        events_path = layout.cond_file(self.pid, cond, "events.jsonl")
        if _finished(events_path):  # killed between trial_end and the transition
            session.send("end_trial", reason=trial_outcome_from_events(events_path)["reason"])
            return
        if layout.cond_dir(self.pid, cond).exists():  # resumed mid-trial
            _set_aside_condition(layout, self.pid, cond)
            session.send("restart", reason="resumed after an interruption")
            return
        self.notify("running", cond)
        if self.calibration is None:
            self.calibration = _load_calibration(_calibration_files(layout, self.pid))
        outcome = _run_condition(self.study, self.pid, cond, self.env, self.calibration, self.streams)
        session.send("end_trial", reason=outcome.reason)

    def _rate(self, session: Session) -> None:
        cond = _current(session)
        self.notify("questionnaire", cond)
        _rate_condition(self.study, self.pid, cond, self.env, self.slog)
        session.send("submit_ratings")

    def _interview(self, session: Session) -> None:
        self.notify("interview", None)
        notes = self.env.interview()
        atomic_write(self.study.layout.sub(self.pid) / f"sub-{self.pid}_interview.txt", notes.rstrip("\n") + "\n")
        session.send("finish")


def _current(session: Session) -> str:
    """The condition the session is at (every state between briefing and the questionnaires has one)."""
    cond = session.model.current
    if cond is None:
        raise SessionStateError(f"session in state {session.state.value!r} has no current condition")
    return cond


def _logged(events_path: Path, kind: str, condition: str) -> bool:
    return events_path.exists() and any(
        e["kind"] == kind and e.get("condition") == condition for e in read_events(events_path)
    )


def _rate_condition(study: StudyFolder, pid: str, cond: str, env: Environment, slog: EventLog) -> None:
    """Ask for what of one condition's questionnaire is not saved yet; each part is written atomically.

    The ratings, then (with ``pairwise_weights``) the TLX comparisons (an
    empty answer, a participant who declined, is saved as a file with no
    rows). The questionnaire's ``outcome`` carries the trial's outcome and
    ``position`` / ``n_conditions`` (the condition's place in the run order). A part
    whose file exists (a resume after a kill) is kept as it is and not asked
    again; its session event is logged if the kill came before it was.
    """
    layout, spec = study.layout, study.protocol.questionnaire
    ratings_path = layout.cond_file(pid, cond, "ratings.tsv")
    if ratings_path.exists():
        log.info("%s %s: ratings already saved (%s); not asked again", pid, cond, ratings_path.name)
        if not _logged(slog.path, "ratings", cond):
            slog("ratings", condition=cond, recovered_from=ratings_path.name)
    else:
        order = study.require(pid).condition_order
        outcome = {**trial_outcome_from_events(layout.cond_file(pid, cond, "events.jsonl")),
                   "position": order.index(cond) + 1, "n_conditions": len(order)}
        ratings = spec.check(env.questionnaire(cond, outcome))
        _write_ratings(ratings_path, pid, cond, ratings, env.simulated)
        slog("ratings", condition=cond, **ratings)
    if not spec.pairwise_weights:
        return
    pairs_path = layout.cond_file(pid, cond, "tlx-pairs.tsv")
    if pairs_path.exists():
        log.info("%s %s: pairwise comparisons already saved; not asked again", pid, cond)
        if not _logged(slog.path, "tlx_pairs", cond):
            slog("tlx_pairs", condition=cond, recovered_from=pairs_path.name)
        return
    keys = [item.key for item in spec.tlx_subscales]
    answered = env.tlx_pairs(cond, pair_sequence(keys, f"{pid}-{cond}"))
    choices = check_pairs(answered, keys) if answered else []  # none: the participant declined
    write_pairs(pairs_path, pid, cond, choices, env.simulated)
    slog("tlx_pairs", condition=cond, chosen=[c.chosen for c in choices], declined=not choices)


def _default_provenance(protocol: StudyProtocol, env: Environment) -> dict[str, Any]:
    """The software and protocol of a run whose caller gave no provenance (the demo)."""
    from study.provenance import software

    return {"started_wall": wall_now(), **software(), "protocol_file": str(protocol.path),
            "protocol_sha256": protocol.sha256, "simulated": env.simulated, "dry_run": env.dry_run}


def _run_condition(
    study: StudyFolder, pid: str, cond: str, env: Environment, calibration: CalibrationResult,
    streams: StreamFactory | None = None,
) -> TrialOutcome:
    """Record one trial into ``cond-<c>/``; the environment's parts are cleaned up and the files closed either way."""
    layout, protocol = study.layout, study.protocol
    make_dirs(layout.cond_dir(pid, cond))
    clock = env.trial_clock()
    room = _room(protocol)
    rec = TrialRecorder(
        EventLog(layout.cond_file(pid, cond, "events.jsonl"), clock),
        BagRecorder(layout.cond_file(pid, cond, "bag"), room=room),
        open_trajectory(layout.cond_file(pid, cond, "trajectory.csv")),
    )
    parts: TrialParts | None = None
    try:
        parts = env.trial(cond, clock, rec, calibration)
        if streams is not None:
            rec.attach(streams(pid, cond, clock))
        setup = TrialSetup(
            participant_id=pid, condition=cond, controller=parts.controller, link=parts.link, clock=clock,
            phases=protocol.task.phases, timeout_s=protocol.task.timeout_s, rate_hz=protocol.study.control_rate_hz,
            room=room, auto_phases=env.auto_phases, feed=parts.feed, actor=parts.actor, console=parts.console,
            pace=env.pace, simulated=env.simulated, dry_run=env.dry_run,
        )
        with parts.link:
            outcome = run_trial(setup, rec)
    finally:
        if parts is not None and parts.cleanup is not None:
            parts.cleanup()
        rec.close()
    log.info("%s %s: %s after %.1f s", pid, cond, outcome.reason, outcome.duration_s)
    return outcome


def _room(protocol: StudyProtocol) -> Room:
    from interfaces.stretch.room import Room

    return Room.from_mapping(protocol.raw)
