"""``stream`` suite: the paper's tactile decoder and ours on long continuous grasp streams.

For each hand model (:mod:`study.bench.hands`) and simulated participant:

1. **calibrate through the session's calibration**: the participant follows
   the prompt timeline of ``protocols/pilot.toml`` (:meth:`SimulatedParticipant.calibration_source`),
   :func:`study.calibration.capture_calibration` records the windows and their
   lead-ins, and :func:`study.calibration.train_and_report` trains each
   decoder's model from that one capture (the paper's CK-SVM for
   ``pilot.toml``, the responsive model for ``pilot-responsive.toml``), both
   on all the windows: the paper's model with ``split = "nested-cv"`` (the
   pilot's 160/40 split would train it on 160 of the 200 the responsive
   model gets; its reported accuracy is then the nested CV's);
2. **one long stream** (``stream_s``) at 50 Hz (clock drift +-2 %, 2 ms
   jitter): the hand holds random intents for 2 to 6 s each (each different
   from the one before); every 20 to 40 s it lets go for 0.5 to 1 s and takes
   the handle again (a new placement: rotation, forces) with 2 s of neutral;
3. **the session's TactileController** of each protocol, with its calibration's
   grip threshold, is fed every frame; each decoder step is recorded with
   whether the controller was halted (released grip).

Scored per decoder, pooled over the participants of a hand model
(:func:`score_stream`): per-step accuracy of the classifier (and of the
emitted command) on steady holds (1.2 s or more into a hold: the one-second
window and the press's rise are past, and 2.5 s or more after a re-grip);
latency from a hold's start to the first emitted matching command, for motion
and stop holds (a hold never matched counts as its whole length and as
missed); stop latency; false motion commands and false stops per minute
(the onset of an emitted command that was not held at any time in the last
second); the share of steps emitting an unsupported motion command.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from interfaces.tactile.controller import TactileController
from interfaces.tactile.sim_source import SimulatedTactileSource, intent_at
from interfaces.types import INTENT_LABELS, Intent, TactileFrame
from study.bench.hands import HANDS, TUNED_ON, participant

if TYPE_CHECKING:
    from study.protocol import Protocol

__all__ = ["DECODERS", "Steps", "bench_schedule", "drive", "run", "score_stream", "summarise"]

_PROTOCOLS = Path(__file__).resolve().parents[2] / "protocols"
#: Decoder name -> the protocol whose [conditions.tactile] it is.
DECODERS: dict[str, Path] = {"paper": _PROTOCOLS / "pilot.toml", "responsive": _PROTOCOLS / "pilot-responsive.toml"}
BENCH_SEED = 101  # the benchmark's participants (the responsive settings were chosen on seed 2000)
STEADY_S = 1.2  # a step this long into a hold sees only the hold (1 s window + the press's rise)
AFTER_REGRIP_S = 2.5  # and this long after a re-grip (the decoder restarts on a released grip)
FALSE_WINDOW_S = 1.0  # an emitted command is false when not held at any time in the last second
REGRIP_NEUTRAL_S = 2.0
TARGETS = {  # issue 13, for the responsive decoder on every hand model
    "latency_median_s": 0.6,
    "latency_p90_s": 1.0,
    "stop_latency_p90_s": 0.6,
    "missed_share": 0.02,
    "false_motion_per_min": 0.2,
    "latency_median_ratio_to_paper": 0.6,
}

Schedule = list[tuple[float, Intent | None]]


def bench_schedule(duration_s: float, rng: np.random.Generator) -> tuple[Schedule, list[float]]:
    """Random holds of 2 to 6 s with a release and re-grip every 20 to 40 s.

    Every scored hold is whole: a hold the stream's end would cut short is
    not held (the hand stays in neutral, or in the hold before it when that
    was neutral), so no hold counts as missed for lack of time. The draws
    are the same either way, so every earlier hold and frame is unchanged.

    Returns
    -------
    schedule : list of (start_s, intent or None)
        None is the hand off the handle.
    regrips : list of float
        When the hand takes the handle again (the first grasp at 0 included), s.
    """
    schedule: Schedule = []
    regrips: list[float] = []
    t = 0.0
    while t < duration_s:
        regrips.append(t)
        schedule.append((t, Intent.NEUTRAL))
        placement_end = t + float(rng.uniform(20.0, 40.0))
        t += REGRIP_NEUTRAL_S
        current: Intent = Intent.NEUTRAL
        while t < min(placement_end, duration_s):
            previous = current
            current = [i for i in INTENT_LABELS if i is not current][int(rng.integers(len(INTENT_LABELS) - 1))]
            length = float(rng.uniform(2.0, 6.0))
            if t + length > duration_s:  # cut by the stream's end: not held
                if previous is not Intent.NEUTRAL:
                    schedule.append((t, Intent.NEUTRAL))
            else:
                schedule.append((t, current))
            t += length
        if t < duration_s:
            schedule.append((t, None))
            t += float(rng.uniform(0.5, 1.0))
    return schedule, regrips


@dataclass(frozen=True)
class Steps:
    """One decoder's steps on one stream."""

    t: np.ndarray  # (n,) s
    raw: np.ndarray  # (n,) labels: the classifier's output
    emitted: np.ndarray  # (n,) labels: what the filter let through
    halted: np.ndarray  # (n,) bool: the controller held zero (released grip) at that step


def drive(controller: TactileController, frames: Sequence[TactileFrame]) -> Steps:
    """Feed every frame to ``controller`` (started here); record each decoder step."""
    controller.start()
    t, raw, emitted, halted = [], [], [], []
    for frame in frames:
        step = controller.feed(frame)
        controller.poll(frame.t)
        if step is not None:
            t.append(step.t)
            raw.append(step.raw.label)
            emitted.append(step.emitted.label)
            halted.append(controller.halted_reason is not None)
    controller.stop()
    return Steps(np.array(t), np.array(raw), np.array(emitted), np.array(halted, dtype=bool))


def _held(schedule: Schedule, t: float) -> int:
    intent = intent_at(schedule, t)
    return -1 if intent is None else intent.label


def score_stream(steps: Steps, schedule: Schedule, regrips: Sequence[float], duration_s: float) -> dict[str, Any]:
    """Counts and lists for one decoder on one stream (pooled by :func:`summarise`)."""
    starts = np.array([s for s, _ in schedule])
    labels = [(-1 if i is None else i.label) for _, i in schedule]
    live = ~steps.halted
    held = np.array([_held(schedule, t) for t in steps.t])
    since_hold = steps.t - starts[np.searchsorted(starts, steps.t, side="right") - 1]
    regrip_times = np.asarray(regrips)
    since_regrip = steps.t - regrip_times[np.searchsorted(regrip_times, steps.t, side="right") - 1]
    steady = live & (held >= 0) & (since_hold >= STEADY_S) & (since_regrip >= AFTER_REGRIP_S)
    latencies, stop_latencies, missed = [], [], 0
    for k, (start, intent) in enumerate(schedule):
        if intent is None or intent is Intent.NEUTRAL:
            continue
        end = starts[k + 1] if k + 1 < len(starts) else duration_s
        hit = np.flatnonzero(live & (steps.t >= start) & (steps.t < end) & (steps.emitted == intent.label))
        latency = float(steps.t[hit[0]] - start) if hit.size else float(end - start)
        missed += not hit.size
        latencies.append(latency)
        if intent is Intent.STOP:
            stop_latencies.append(latency)
    false_motion = false_stops = unsupported_steps = 0
    for i in np.flatnonzero(live & (steps.emitted != Intent.NEUTRAL.label)):
        e = int(steps.emitted[i])
        lo = np.searchsorted(starts, steps.t[i] - FALSE_WINDOW_S, side="right") - 1
        hi = np.searchsorted(starts, steps.t[i], side="right")
        if e in labels[max(lo, 0) : hi]:
            continue
        unsupported_steps += e != Intent.STOP.label
        if i == 0 or steps.emitted[i - 1] != e or not live[i - 1]:
            false_stops += e == Intent.STOP.label
            false_motion += e != Intent.STOP.label
    return {
        "steady_steps": int(steady.sum()),
        "steady_raw_correct": int(np.sum(steps.raw[steady] == held[steady])),
        "steady_emitted_correct": int(np.sum(steps.emitted[steady] == held[steady])),
        "latencies": latencies,
        "stop_latencies": stop_latencies,
        "missed": missed,
        "false_motion": false_motion,
        "false_stops": false_stops,
        "unsupported_motion_steps": unsupported_steps,
        "live_steps": int(live.sum()),
        "minutes": duration_s / 60.0,
    }


def summarise(parts: Sequence[dict[str, Any]], cv: Sequence[float]) -> dict[str, Any]:
    """The reported figures of one decoder on one hand model (``cv``: each participant's calibration CV)."""
    lat = np.concatenate([np.asarray(p["latencies"], dtype=float) for p in parts])
    stop = np.concatenate([np.asarray(p["stop_latencies"], dtype=float) for p in parts])
    steady = sum(p["steady_steps"] for p in parts)
    minutes = sum(p["minutes"] for p in parts)
    return {
        "calibration_cv_accuracy": float(np.mean(cv)),
        "steady_step_accuracy": sum(p["steady_raw_correct"] for p in parts) / steady,
        "steady_emitted_accuracy": sum(p["steady_emitted_correct"] for p in parts) / steady,
        "latency_median_s": float(np.median(lat)),
        "latency_p90_s": float(np.percentile(lat, 90)),
        "stop_latency_median_s": float(np.median(stop)),
        "stop_latency_p90_s": float(np.percentile(stop, 90)),
        "missed_share": sum(p["missed"] for p in parts) / len(lat),
        "false_motion_per_min": sum(p["false_motion"] for p in parts) / minutes,
        "false_stops_per_min": sum(p["false_stops"] for p in parts) / minutes,
        "unsupported_motion_step_share": sum(p["unsupported_motion_steps"] for p in parts)
        / sum(p["live_steps"] for p in parts),
        "holds_scored": int(len(lat)),
        "stop_holds": int(len(stop)),
        "steady_steps": int(steady),
        "minutes": minutes,
    }


def _targets(ours: dict[str, Any], paper: dict[str, Any]) -> dict[str, bool]:
    ratio = ours["latency_median_s"] / paper["latency_median_s"]
    return {
        **{key: bool(ours[key] <= limit) for key, limit in TARGETS.items() if key in ours},
        "latency_median_ratio_to_paper": bool(ratio <= TARGETS["latency_median_ratio_to_paper"]),
    }


def _on_all_windows(protocol: Protocol) -> Protocol:
    """The protocol with the paper's model trained on every window (``split = "nested-cv"``)."""
    calibration = dataclasses.replace(protocol.calibration, split="nested-cv")
    return dataclasses.replace(protocol, calibration=calibration)


def _participant_run(hand: str, index: int, stream_s: float, protocols: dict[str, Any]) -> dict[str, Any]:
    """Calibrate one simulated participant once, train both decoders, drive both on one stream."""
    from study.calibration import HeadlessCalibrationUI, capture_calibration, train_and_report

    person = participant(hand, index, BENCH_SEED)
    spec = protocols["paper"].calibration
    capture = capture_calibration(person.calibration_source(spec), spec, HeadlessCalibrationUI())
    rng = np.random.default_rng([BENCH_SEED, index, HANDS.index(hand), 0x5745])
    schedule, regrips = bench_schedule(stream_s, rng)
    rate = 50.0 * (1.0 + float(rng.uniform(-0.02, 0.02)))
    frames = list(SimulatedTactileSource(person.grip, schedule, stream_s, rng, rate_hz=rate, jitter_s=0.002))
    out: dict[str, Any] = {}
    for name, protocol in protocols.items():
        model, report = train_and_report(
            capture.X, capture.y, protocol.calibration, random_state=index, lead_in=capture.lead_in
        )
        controller = TactileController(
            protocol.controller_config("tactile"), model, grip_threshold=report["grip_threshold"]
        )
        steps = drive(controller, frames)
        out[name] = {"score": score_stream(steps, schedule, regrips, stream_s), "cv": report["accuracy"]}
    return out


def run(
    quick: bool = False,
    *,
    participants: int | None = None,
    stream_s: float | None = None,
    hands: Sequence[str] = HANDS,
) -> dict[str, Any]:
    """All figures of the suite; ``quick``: one participant per hand, one minute of stream."""
    from threadpoolctl import threadpool_limits

    from study.protocol import load_protocol

    n = participants if participants is not None else (1 if quick else 4)
    duration = stream_s if stream_s is not None else (60.0 if quick else 480.0)
    protocols = {name: _on_all_windows(load_protocol(path)) for name, path in DECODERS.items()}
    out: dict[str, Any] = {
        "load_average_1min_at_start": os.getloadavg()[0],
        "participants_per_hand": n,
        "stream_s_per_participant": duration,
        "seed": BENCH_SEED,
        "tuned_on": TUNED_ON,
        "decoders": {name: _config_summary(p) for name, p in protocols.items()},
        "hands": {},
    }
    with threadpool_limits(1):  # one BLAS thread: the small per-step products are slower with more
        for hand in hands:
            runs = [_participant_run(hand, i, duration, protocols) for i in range(n)]
            figures = {
                name: summarise([r[name]["score"] for r in runs], [r[name]["cv"] for r in runs])
                for name in protocols
            }
            figures["responsive_to_paper_latency_median"] = (
                figures["responsive"]["latency_median_s"] / figures["paper"]["latency_median_s"]
            )
            figures["targets_met"] = _targets(figures["responsive"], figures["paper"])
            out["hands"][hand] = figures
    out["load_average_1min_at_end"] = os.getloadavg()[0]
    return out


def _config_summary(protocol: Any) -> dict[str, Any]:
    config = protocol.controller_config("tactile")
    fields = ("model", "output_filter", "window_s", "step_s", "window_samples", "buffer_length")
    summary = {f: getattr(config, f) for f in fields}
    summary["filter_params"] = {
        k: dict(v) if isinstance(v, Mapping) else v
        for k, v in config.filter_params.get(config.output_filter, {}).items()
    }
    summary["protocol"] = protocol.path.name
    return summary
