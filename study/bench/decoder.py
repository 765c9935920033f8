"""``decoder`` suite: the real-time tactile path's speed and the output filters' trade-off.

Figures (see BENCHMARKS.md, "Real-time tactile path"):

* ``step_latency_ms``: p50 / p99 of one decoder step (resampling, features,
  CK-SVM, output filter) from the frame's arrival, wall time, on a trained
  CK-SVM of a simulated participant;
* ``cpu_share_10hz``: CPU time of the decoder thread over wall time while it
  is fed 50 Hz frames in real time and steps at 10 Hz (1.0 = one core);
* ``filters``: per output filter, on long simulated streams with intent
  changes at random times, the median and p90 time from an intent change to
  the emitted command (a change never emitted before the next one counts as
  the whole hold: censored, so a filter cannot look fast by missing), the
  share of such misses, and false commands per minute (onsets of an emitted
  command that the participant did not hold at any time in the decoder's
  window).
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from interfaces.tactile.controller import TactileConfig
from interfaces.tactile.decoder import StreamingDecoder
from interfaces.tactile.output_filter import OutputFilter
from interfaces.tactile.sim_source import SimulatedTactileSource, intent_at, random_schedule
from interfaces.types import Intent, TactileFrame

__all__ = ["compare_filters", "record_stream", "replay", "run", "score_filter"]

BENCH_PARTICIPANTS = (101, 102, 103)
FILTERS_COMPARED = ("unanimous", "asymmetric", "hysteresis")


def _participant(pid: int) -> tuple[Any, Any]:
    """A fitted CK-SVM on simulated participant ``pid``'s calibration set, and the grip model."""
    from interfaces.tactile import GripModel, grip_dataset, make_intent_classifier

    X, y = grip_dataset(pid)
    clf = make_intent_classifier("ck-svm", random_state=0).fit(X, y)
    # The same grip model grip_dataset(pid) draws its calibration from.
    model = GripModel.for_participant(np.random.default_rng([pid, 0x6772]))
    return clf, model


class _Recorder:
    """Wraps a classifier: ``predict`` also records ``decision_function`` for the score filters."""

    def __init__(self, clf: Any) -> None:
        self.clf = clf
        self.classes_ = clf.classes_
        self.labels: list[int] = []
        self.scores: list[np.ndarray] = []

    def predict(self, X: Any) -> Any:
        label = self.clf.predict(X)
        self.labels.append(int(np.asarray(label).ravel()[0]))
        self.scores.append(np.asarray(self.clf.decision_function(X), dtype=float).ravel())
        return label


@dataclass(frozen=True)
class Stream:
    """One simulated stream's decoder steps (the classifier's output before any filter)."""

    schedule: list[tuple[float, Intent | None]]
    duration_s: float
    t: np.ndarray  # (n_steps,) s
    raw: list[Intent]  # predict()
    raw_scores: list[Intent]  # argmax of the scores (what a score filter's decoder uses)
    scores: np.ndarray  # (n_steps, 5)


def _frames(model: Any, schedule: list[tuple[float, Intent | None]], duration_s: float,
            rng: np.random.Generator, regrip_s: float) -> Iterator[TactileFrame]:
    """The stream in chunks of ``regrip_s``: the participant's hand placement is redrawn each chunk."""
    drift = float(rng.uniform(-0.02, 0.02))
    for start in np.arange(0.0, duration_s, regrip_s):
        length = min(regrip_s, duration_s - start)
        current = intent_at(schedule, start)
        sub = [(0.0, current)] + [(s - start, i) for s, i in schedule if start < s < start + length]
        rate = 50.0 * (1.0 + drift)
        source = SimulatedTactileSource(model, sub, length, rng, rate_hz=rate, jitter_s=0.002, t0=start)
        yield from source


def record_stream(
    clf: Any, model: Any, duration_s: float, seed: int, config: TactileConfig, *, regrip_s: float = 30.0
) -> Stream:
    """Stream a random intent schedule through the decoder once, recording every step.

    Every ``regrip_s`` the hand is placed anew (a new trial rotation, force
    and patch placement of the grip model), so a long stream averages over
    placements instead of depending on one.
    """
    rng = np.random.default_rng(seed)
    schedule = random_schedule(duration_s, rng)
    rec = _Recorder(clf)
    decoder = StreamingDecoder(
        rec, config.make_filter("unanimous"), window_s=config.window_s, step_s=config.step_s,
        window_samples=config.window_samples, max_gap_s=config.sensor_silence_s,
    )
    frames = _frames(model, schedule, duration_s, rng, regrip_s)
    times = [s.t for frame in frames if (s := decoder.push(frame)) is not None]
    scores = np.array(rec.scores)
    return Stream(
        schedule=schedule,
        duration_s=duration_s,
        t=np.array(times),
        raw=[Intent.from_label(label) for label in rec.labels],
        raw_scores=[Intent.from_label(int(rec.classes_[i])) for i in scores.argmax(axis=1)],
        scores=scores,
    )


def replay(stream: Stream, output_filter: OutputFilter) -> list[Intent]:
    """The emitted intents of ``output_filter`` on a recorded stream (as the live decoder feeds it)."""
    output_filter.reset()
    if getattr(output_filter, "uses_scores", False):
        return [output_filter.update(r, s) for r, s in zip(stream.raw_scores, stream.scores, strict=True)]
    return [output_filter.update(r) for r in stream.raw]


def score_filter(stream: Stream, emitted: Sequence[Intent], window_s: float) -> dict[str, Any]:
    """Decision latency, misses and false commands of one filter's output on one stream."""
    starts = np.array([s for s, _ in stream.schedule])
    intents = [i for _, i in stream.schedule]
    t = stream.t
    latencies: list[float] = []
    hits: list[float] = []
    stop_latencies: list[float] = []
    missed = 0
    for k in range(1, len(starts)):
        target = intents[k]
        if target is None or target is Intent.NEUTRAL:
            continue
        end = starts[k + 1] if k + 1 < len(starts) else stream.duration_s
        hit = np.nonzero((t >= starts[k]) & (t < end) & np.array([e is target for e in emitted]))[0]
        if hit.size == 0:  # never emitted while held: censored at the hold's length
            missed += 1
            latency = float(end - starts[k])
        else:
            latency = float(t[hit[0]] - starts[k])
            hits.append(latency)
        latencies.append(latency)
        if target is Intent.STOP:
            stop_latencies.append(latency)
    false_onsets = 0
    false_stops = 0
    false_steps = 0
    for i, e in enumerate(emitted):
        if e is Intent.NEUTRAL:
            continue
        lo = np.searchsorted(starts, t[i] - window_s, side="right") - 1
        hi = np.searchsorted(starts, t[i], side="right")
        allowed = set(intents[max(lo, 0) : hi])
        if e not in allowed:
            false_steps += 1
            if i == 0 or emitted[i - 1] is not e:
                false_onsets += 1
                false_stops += e is Intent.STOP
    return {
        "latencies": latencies,
        "hit_latencies": hits,
        "stop_latencies": stop_latencies,
        "missed": missed,
        "changes": len(latencies),
        "false_onsets": false_onsets,
        "false_stops": false_stops,
        "false_steps": false_steps,
        "steps": len(emitted),
        "minutes": stream.duration_s / 60.0,
    }


def summarise(parts: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Pool per-stream scores into the figures reported."""
    def pooled(key: str) -> np.ndarray:
        return np.concatenate([np.asarray(p[key], dtype=float) for p in parts]) if parts else np.array([])

    lat, hits, stop = pooled("latencies"), pooled("hit_latencies"), pooled("stop_latencies")
    minutes = sum(p["minutes"] for p in parts)
    changes = sum(p["changes"] for p in parts)
    return {
        "latency_median_s": float(np.median(lat)) if lat.size else float("nan"),
        "latency_p90_s": float(np.percentile(lat, 90)) if lat.size else float("nan"),
        "hit_latency_median_s": float(np.median(hits)) if hits.size else float("nan"),
        "stop_latency_median_s": float(np.median(stop)) if stop.size else float("nan"),
        "stop_latency_p90_s": float(np.percentile(stop, 90)) if stop.size else float("nan"),
        "missed_share": sum(p["missed"] for p in parts) / changes if changes else float("nan"),
        "false_commands_per_min": sum(p["false_onsets"] for p in parts) / minutes,
        "false_motion_per_min": sum(p["false_onsets"] - p["false_stops"] for p in parts) / minutes,
        "false_stops_per_min": sum(p["false_stops"] for p in parts) / minutes,
        "false_step_share": sum(p["false_steps"] for p in parts) / sum(p["steps"] for p in parts),
        "intent_changes": changes,
        "minutes": minutes,
    }


def compare_filters(
    participants: Sequence[int], duration_s: float, config: TactileConfig, seed: int = 0
) -> dict[str, Any]:
    """Filter comparison on one long stream per participant (all filters see the same steps)."""
    per_filter: dict[str, list[dict[str, Any]]] = {name: [] for name in FILTERS_COMPARED}
    raw_acc: list[float] = []
    for pid in participants:
        clf, model = _participant(pid)
        stream = record_stream(clf, model, duration_s, seed * 1000 + pid, config)
        truth = [intent_at(stream.schedule, t) for t in stream.t]
        raw_acc.append(float(np.mean([r is g for r, g in zip(stream.raw, truth, strict=True)])))
        for name in FILTERS_COMPARED:
            emitted = replay(stream, config.make_filter(name))
            per_filter[name].append(score_filter(stream, emitted, config.window_s))
    out: dict[str, Any] = {name: summarise(parts) for name, parts in per_filter.items()}
    out["raw_step_accuracy"] = float(np.mean(raw_acc))
    out["participants"] = list(participants)
    out["stream_s_per_participant"] = duration_s
    return out


def step_latency(clf: Any, model: Any, config: TactileConfig, n_steps: int) -> dict[str, float]:
    """p50 / p99 of one decoder step (wall and CPU), ms, fed as fast as possible."""
    duration = config.window_s + n_steps * config.step_s + 1.0
    schedule = random_schedule(duration, 7)
    source = SimulatedTactileSource(model, schedule, duration, 8)
    decoder = StreamingDecoder(
        clf, config.make_filter(), window_s=config.window_s, step_s=config.step_s,
        window_samples=config.window_samples, max_gap_s=config.sensor_silence_s,
    )
    wall: list[float] = []
    cpu: list[float] = []
    frame_wall: list[float] = []
    for frame in source:
        w0, c0 = time.perf_counter(), time.thread_time()
        step = decoder.push(frame)
        w1, c1 = time.perf_counter(), time.thread_time()
        if step is None:
            frame_wall.append(w1 - w0)
        else:
            wall.append(w1 - w0)
            cpu.append(c1 - c0)
    return {
        "step_wall_p50_ms": 1e3 * float(np.percentile(wall, 50)),
        "step_wall_p99_ms": 1e3 * float(np.percentile(wall, 99)),
        "step_cpu_p50_ms": 1e3 * float(np.percentile(cpu, 50)),
        "step_cpu_p99_ms": 1e3 * float(np.percentile(cpu, 99)),
        "frame_only_wall_p50_ms": 1e3 * float(np.percentile(frame_wall, 50)),
        "steps": len(wall),
    }


def cpu_share(clf: Any, model: Any, config: TactileConfig, seconds: float) -> dict[str, float]:
    """CPU share of the decoder fed 50 Hz frames in real time (steps at 10 Hz), 1.0 = one core."""
    schedule = random_schedule(seconds + 1.0, 9)
    source = SimulatedTactileSource(model, schedule, seconds + 1.0, 10, realtime=True)
    decoder = StreamingDecoder(
        clf, config.make_filter(), window_s=config.window_s, step_s=config.step_s,
        window_samples=config.window_samples, max_gap_s=config.sensor_silence_s,
    )
    busy = 0.0
    steps = 0
    w0: float | None = None
    for frame in source:  # the source sleeps between frames; only the decoder's own work is timed
        c0 = time.thread_time()
        stepped = decoder.push(frame) is not None
        c1 = time.thread_time()
        if w0 is None:  # measure from the first full window on: 50 Hz frames, 10 Hz steps
            if stepped:
                w0 = time.perf_counter()
            continue
        busy += c1 - c0
        steps += stepped
    wall = time.perf_counter() - (w0 if w0 is not None else time.perf_counter())
    return {"cpu_share_10hz": busy / wall, "wall_s": wall, "steps": steps, "steps_per_s": steps / wall}


def run(quick: bool = False) -> dict[str, Any]:
    """All figures of the suite; ``quick`` shortens every measurement."""
    import os

    config = TactileConfig.from_mapping(_pilot_tactile())
    clf, model = _participant(BENCH_PARTICIPANTS[0])
    out: dict[str, Any] = {
        "load_average_1min_at_start": os.getloadavg()[0],  # the wall-time tail depends on it
        "step_latency": step_latency(clf, model, config, 100 if quick else 2000),
        "cpu": cpu_share(clf, model, config, 2.0 if quick else 10.0),
        "config": {
            "output_filter_params": {n: _filter_params(config.make_filter(n)) for n in FILTERS_COMPARED},
            "buffer_length": config.buffer_length,
        },
    }
    out["filters"] = compare_filters(
        BENCH_PARTICIPANTS[:1] if quick else BENCH_PARTICIPANTS, 120.0 if quick else 600.0, config
    )
    return out


def _filter_params(f: OutputFilter) -> dict[str, Any]:
    params = {k: v for k, v in vars(f).items() if not k.startswith("_")}
    return {k: ({i.value: x for i, x in v.items()} if isinstance(v, dict) else v) for k, v in params.items()}


def _pilot_tactile() -> dict[str, Any]:
    """``[conditions.tactile]`` of the shipped pilot protocol."""
    from interfaces.compat import tomllib
    from study.protocol import DEFAULT_PROTOCOL

    return dict(tomllib.loads(DEFAULT_PROTOCOL.read_text())["conditions"]["tactile"])

