"""``study`` suite: the simulated study (``tacnav demo``) over many seeds, per protocol.

For each protocol (``protocols/pilot.toml`` with the paper's decoder and
``protocols/pilot-responsive.toml`` with ours) and each seed, the whole
simulated study runs as ``tacnav demo --protocol FILE --seed S`` does (six
participants, calibration, the three conditions in Latin-square order), into
a temporary folder, without the report. Every trial's outcome is read back
from its event log (:func:`study.runner.trial_outcome_from_events`): why it
ended (``returned`` = task completed, ``timeout``), its duration, collisions.

Reported per protocol and condition: trials, completed, timeouts, median and
quartiles of the completion time of completed trials, collisions per trial;
and the Tac-Nav median over the joystick's (the issue's target: within 15 %).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from study.bench.stream import DECODERS

__all__ = ["run", "study_outcomes", "summarise_outcomes"]

SEEDS = tuple(range(10))
PARTICIPANTS = 6


def study_outcomes(protocol_path: Path, seed: int, participants: int, out: Path) -> list[dict[str, Any]]:
    """Run one simulated study into ``out``; one row per trial (participant, condition, outcome)."""
    from study.demo import run_demo
    from study.protocol import load_protocol
    from study.runner import trial_outcome_from_events
    from study.storage import StudyLayout

    protocol = load_protocol(protocol_path)
    result = run_demo(out, participants=participants, seed=seed, protocol=protocol, report=False,
                      jobs=min(2, os.cpu_count() or 1))
    layout = StudyLayout(out)
    rows = []
    for pid in result.participants:
        for condition in protocol.study.conditions:
            outcome = trial_outcome_from_events(layout.cond_file(pid, condition, "events.jsonl"))
            rows.append({"seed": seed, "participant": pid, "condition": condition, **outcome})
    return rows


def summarise_outcomes(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per condition: trials, completed, timeouts, completion-time median / quartiles, collisions per trial."""
    out: dict[str, Any] = {}
    for condition in sorted({r["condition"] for r in rows}):
        mine = [r for r in rows if r["condition"] == condition]
        done = np.array([r["duration_s"] for r in mine if r["reason"] == "returned"], dtype=float)
        out[condition] = {
            "trials": len(mine),
            "completed": int(done.size),
            "timeouts": sum(r["reason"] == "timeout" for r in mine),
            "other_ends": sorted({str(r["reason"]) for r in mine} - {"returned", "timeout"}),
            "completion_median_s": float(np.median(done)) if done.size else float("nan"),
            "completion_q1_s": float(np.percentile(done, 25)) if done.size else float("nan"),
            "completion_q3_s": float(np.percentile(done, 75)) if done.size else float("nan"),
            "completion_max_s": float(done.max()) if done.size else float("nan"),
            "collisions_per_trial": sum(r["collisions"] for r in mine) / len(mine),
        }
    if "tactile" in out and "joystick" in out:
        tactile, joystick = out["tactile"]["completion_median_s"], out["joystick"]["completion_median_s"]
        out["tactile_to_joystick_median"] = tactile / joystick
    return out


def run(quick: bool = False, *, seeds: tuple[int, ...] | None = None) -> dict[str, Any]:
    """Both protocols over ``SEEDS`` (``quick``: seed 0 only, two participants)."""
    seeds = seeds if seeds is not None else ((0,) if quick else SEEDS)
    participants = 2 if quick else PARTICIPANTS
    out: dict[str, Any] = {
        "load_average_1min_at_start": os.getloadavg()[0],
        "seeds": list(seeds),
        "participants_per_seed": participants,
        "protocols": {},
    }
    for name, path in DECODERS.items():
        started = time.perf_counter()
        rows: list[dict[str, Any]] = []
        for seed in seeds:
            with tempfile.TemporaryDirectory(prefix="tacnav-bench-study-") as tmp:
                rows += study_outcomes(path, seed, participants, Path(tmp) / "study")
        out["protocols"][path.name] = {
            "decoder": name,
            **summarise_outcomes(rows),
            "wall_s": time.perf_counter() - started,
            "trials": rows,
        }
    out["load_average_1min_at_end"] = os.getloadavg()[0]
    return out
