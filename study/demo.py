"""``tacnav demo``: the whole pilot study with simulated participants, then the report.

For each of ``n`` simulated participants: register (Latin-square order by
enrolment), calibrate (the simulated grip through the prompts, the CK-SVM
trained and cross-validated), run the three conditions in the participant's
order on the ``sim`` robot under a manual clock (faster than real time),
answer the questionnaire from the synthetic model, then the analysis
(``analysis.report.build_report``) writes the report. Everything the demo
writes is marked simulated.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from study.counterbalance import participant_count_warning
from study.errors import DataRefusalError, UsageError
from study.participant_sim import SimulatedParticipant, model_record
from study.protocol import DEFAULT_PROTOCOL, Protocol, load_protocol
from study.registry import StudyFolder
from study.runner import run_participant
from study.sim_env import SimEnvironment
from study.storage import atomic_write

__all__ = ["DEFAULT_PROTOCOL", "DemoResult", "prepare_out", "run_demo"]

log = logging.getLogger(__name__)



@dataclass
class DemoResult:
    """Where the demo wrote its study and report, and how long it took."""

    data_dir: Path
    report: Path | None
    participants: list[str]
    seconds: float
    warning: str | None


def _not_simulated(out: Path) -> str | None:
    """Why ``out`` is not an all-simulated study folder (None when it is one).

    All-simulated: the description says ``simulated: true``, every row of
    ``participants.tsv`` does, every ``sub-*`` folder is listed there, and no
    ``session.json`` says otherwise. Anything unreadable counts as real.
    """
    from study.storage import read_participants

    desc = out / "dataset_description.json"
    try:
        if not (desc.exists() and json.loads(desc.read_text()).get("simulated") is True):
            return "it is not a simulated study"
        rows = read_participants(out / "participants.tsv")
    except (OSError, ValueError, KeyError) as exc:
        return f"its description or participants.tsv cannot be read ({exc})"
    real = [r.participant_id for r in rows if not r.simulated]
    if real:
        return f"participant(s) {real} are real"
    listed = {f"sub-{r.participant_id}" for r in rows}
    for sub in sorted(p for p in out.glob("sub-*") if p.is_dir()):
        if sub.name not in listed:
            return f"{sub.name}/ is not listed in participants.tsv"
        session = sub / "session.json"
        try:
            if session.exists() and json.loads(session.read_text()).get("simulated") is not True:
                return f"{sub.name}/session.json is not marked simulated"
        except (OSError, ValueError) as exc:
            return f"{sub.name}/session.json cannot be read ({exc})"
    return None


def prepare_out(out: Path, *, force: bool) -> None:
    """Refuse an existing, non-empty ``out`` unless ``force`` and it is an all-simulated study.

    Raises
    ------
    DataRefusalError
        If ``out`` holds anything and ``force`` is not given, or holds
        anything not simulated: real data is never deleted, even with --force
        (see :func:`_not_simulated`).
    """
    if not out.exists() or not any(out.iterdir()):
        return
    if not force:
        raise DataRefusalError(f"{str(out)!r} already exists and is not empty: choose another --out, or pass --force")
    reason = _not_simulated(out)
    if reason is not None:
        raise DataRefusalError(
            f"{str(out)!r} is not a simulated study ({reason}): refusing to replace it even with --force"
        )
    log.warning("replacing the simulated study in %s (--force)", out)
    shutil.rmtree(out)


def run_demo(
    out: Path,
    *,
    participants: int = 6,
    seed: int = 0,
    protocol: Protocol | None = None,
    force: bool = False,
    report: bool = True,
    jobs: int = 1,
    on_progress: Callable[[str, str, str | None], None] | None = None,
    lsl: bool = False,
) -> DemoResult:
    """Run the simulated study into ``out``.

    Parameters
    ----------
    out : Path
        The study folder (created; see :func:`prepare_out`).
    participants : int
        How many simulated participants (a multiple of 6 balances the orders).
    seed : int
        Fixes every participant's grip, reactions and answers.
    jobs : int
        Participants run in this many processes at once (each participant's
        data depends only on ``seed`` and its index, not on ``jobs``).
    on_progress : callable, optional
        ``on_progress(participant_id, stage, condition)``.
    lsl : bool
        Open LabStreamingLayer outlets for every trial (``study.lsl``), on
        127.0.0.1 only: the demo points liblsl at the shipped loopback config.
    """
    if isinstance(participants, bool) or not isinstance(participants, int) or participants < 1:
        raise UsageError(f"--participants {participants!r}: expected an integer >= 1")
    protocol = protocol or load_protocol(DEFAULT_PROTOCOL)
    if lsl:
        from interfaces.lsl import require_pylsl, use_loopback_config

        require_pylsl()
        use_loopback_config()  # before any outlet; inherited by the worker processes
    started = time.perf_counter()
    prepare_out(out, force=force)
    study = StudyFolder.open_or_create(out, protocol, simulated=True)
    warning = participant_count_warning(protocol.study.conditions, participants)
    if warning:
        log.warning("%s", warning)
    ids = _register_simulated(study, participants, seed)
    jobs = max(1, min(jobs, participants))
    if jobs == 1:
        for index, pid in enumerate(ids):
            progress = None if on_progress is None else _Direct(on_progress)
            _run_one(out, protocol.path, pid, index, seed, progress, lsl)
    else:
        _run_parallel(out, protocol.path, ids, seed, jobs, on_progress, lsl)
    report_path = None
    if report:
        if on_progress:
            on_progress("", "analysis", None)
        report_path = build_report_if_available(out)
    return DemoResult(out, report_path, ids, time.perf_counter() - started, warning)


def _register_simulated(study: StudyFolder, participants: int, seed: int) -> list[str]:
    """Register S01, S02, ... with each one's simulated-participant model beside its data; their IDs."""
    ids = []
    for index in range(participants):
        pid = f"S{index + 1:02d}"
        study.register(pid, simulated=True)
        person = SimulatedParticipant(index, seed)
        atomic_write(study.layout.sub(pid) / "sim-participant.json", json.dumps(model_record(person), indent=2) + "\n")
        ids.append(pid)
    return ids


class _Direct:
    """Progress straight to the callback (one process)."""

    def __init__(self, callback: Callable[[str, str, str | None], None]) -> None:
        self.callback = callback

    def put(self, item: tuple[str, str, str | None]) -> None:
        self.callback(*item)


def _run_one(
    out: Path, protocol_path: Path, pid: str, index: int, seed: int, progress: Any, lsl: bool = False
) -> str:
    """One participant's whole session (in this process or a worker)."""
    protocol = load_protocol(protocol_path)
    study = StudyFolder.open_or_create(out, protocol, simulated=True)
    env = SimEnvironment(protocol, SimulatedParticipant(index, seed))
    notify = None if progress is None else (lambda stage, cond: progress.put((pid, stage, cond)))
    streams = None
    if lsl:
        from study.lsl import lsl_streams

        streams = lsl_streams(protocol, simulated=True)
    run_participant(study, pid, env, on_stage=notify, streams=streams)
    return pid


def _single_threaded_blas() -> None:
    """Worker initializer: one BLAS/OpenMP thread per worker process.

    The workers already use every core; BLAS threads on top of them only
    contend on the small matrices of a calibration (measured: 2 participants,
    28.4 s with the default threads vs 23.9 s with one thread each).
    """
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _run_parallel(
    out: Path, protocol_path: Path, ids: list[str], seed: int, jobs: int,
    on_progress: Callable[[str, str, str | None], None] | None, lsl: bool = False,
) -> None:
    """Participants in ``jobs`` worker processes (spawned: no SDL or thread state is inherited)."""
    import multiprocessing as mp
    import queue as queue_mod
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")
    with (
        ctx.Manager() as manager,
        ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_single_threaded_blas) as pool,
    ):
        progress = manager.Queue()
        pending = {
            pool.submit(_run_one, out, protocol_path, pid, i, seed, progress, lsl) for i, pid in enumerate(ids)
        }
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for future in done:
                future.result()  # a worker's error surfaces here
            while True:
                try:
                    item = progress.get_nowait()
                except queue_mod.Empty:
                    break
                if on_progress is not None:
                    on_progress(*item)


def build_report_if_available(data_dir: Path) -> Path | None:
    """Run the analysis (``analysis.report.build_report``, into its default
    ``derivatives/report``) if it is installed, else log and skip."""
    try:
        from analysis.report import build_report
    except ImportError as exc:
        log.warning("analysis not available (%s): no report written", exc)
        return None
    return Path(build_report(data_dir))
