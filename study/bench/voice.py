"""Voice benchmark: offline recognition of the committed WAV fixtures.

Each file is recognised twice: with the protocol's fixed thresholds, and with
its voice's enrolment (``enrolment/``: each command said twice by the same
voice at other speeds and pitches, fitted by :func:`interfaces.voice.fit_enrolment`),
as a session's voice condition does. Figures for each: commands recognised correctly (goal >= 95 %), out-of-grammar phrases
accepted as a command (goal <= 1 in 8) and as a *moving* command, the
confusions (and commands accepted as the wrong command), and the recognition latency per utterance (median, p90; wall
time of both decoding passes, audio already in memory).
"""

from __future__ import annotations

import csv
import math
import statistics
import time
from collections import Counter
from pathlib import Path
from typing import Any

SWEEP = (-40.0, -35.0, -30.0, -25.0, -20.5, -15.0)
FIXTURES = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "voice"


def enrol_voices(recognizer: Any, folder: Path = FIXTURES / "enrolment") -> dict[str, Any]:
    """Each voice's :class:`~interfaces.voice.VoiceEnrolment`, from an ``enrolment/`` folder's files."""
    from interfaces.types import Intent
    from interfaces.voice import fit_enrolment

    by_voice: dict[str, list[tuple[Intent, Any]]] = {}
    for row in load_manifest(folder):
        result = recognizer.recognize_file(folder / row["file"])
        by_voice.setdefault(row["voice"], []).append((Intent(row["prompted"]), result))
    return {voice: fit_enrolment(results) for voice, results in by_voice.items()}


def load_manifest(folder: Path = FIXTURES) -> list[dict[str, str]]:
    """The fixture manifest rows (file, expected, text, voice, speed_wpm)."""
    path = folder / "manifest.csv"
    if not path.is_file():
        raise FileNotFoundError(f"voice fixtures not found: {str(path)!r} (run from a clone with tests/)")
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _p90(values: list[float]) -> float:
    return statistics.quantiles(values, n=10, method="inclusive")[-1] if len(values) > 1 else values[0]


def evaluate(
    rows: list[dict[str, str]], folder: Path = FIXTURES, recognizer: Any = None,
    enrolments: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Recognise every row's file and score it against its expected command.

    With ``enrolments`` (voice -> VoiceEnrolment), each file is recognised with
    its voice's enrolment applied; the threshold sweeps then do not apply.
    """
    from interfaces.voice import SphinxCommandRecognizer, parse_command, read_wav_pcm16

    t0 = time.perf_counter()
    recognizer = recognizer or SphinxCommandRecognizer()
    load_s = time.perf_counter() - t0
    confusions: Counter[str] = Counter()
    oog_accepted: list[str] = []
    latencies, factors = [], []
    n_cmd = n_ok = n_confused = n_oog = n_moving = 0
    scored: list[tuple[str, str | None, float, float]] = []  # expected, grammar's command, confidence, margin
    for row in rows:
        if enrolments is not None:
            recognizer.apply_enrolment(enrolments[row["voice"]])
        pcm = read_wav_pcm16(folder / row["file"])
        result = recognizer.recognize_pcm(pcm)
        latencies.append(result.latency_s)
        factors.append(result.latency_s / (len(pcm) / 2 / 16000))
        got = result.command.value if result.command is not None else None
        heard_cmd = parse_command(result.text)
        margin = float(result.margin) if result.margin is not None else -math.inf
        scored.append((row["expected"], heard_cmd.value if heard_cmd else None, float(result.confidence), margin))
        if row["expected"]:
            n_cmd += 1
            n_ok += got == row["expected"]
            n_confused += got is not None and got != row["expected"]
            if got != row["expected"]:
                why = f"rejected, heard {result.text!r} at {result.confidence:.1f}, margin {margin:.1f}"
                heard = why if got is None else got
                confusions[f"{row['expected']} -> {heard} ({row['voice']}, {row['speed_wpm']} wpm)"] += 1
        else:
            n_oog += 1
            if got is not None:
                oog_accepted.append(f"{row['text']!r} -> {got} at {result.confidence:.1f} ({row['voice']})")
                n_moving += got != "stop"
    out = {
        "commands_total": n_cmd,
        "commands_correct": n_ok,
        "commands_correct_pct": round(100.0 * n_ok / n_cmd, 1) if n_cmd else None,
        "commands_confused": n_confused,
        "command_errors": dict(sorted(confusions.items())),
        "oog_total": n_oog,
        "oog_accepted": len(oog_accepted),
        "oog_accepted_moving": n_moving,
        "oog_accepted_phrases": oog_accepted,
        "latency_ms_median": round(1000 * statistics.median(latencies), 1),
        "latency_ms_p90": round(1000 * _p90(latencies), 1),
        "real_time_factor_median": round(statistics.median(factors), 3),
        "recognizer_load_s": round(load_s, 2),
        "min_confidence_move": recognizer.min_confidence_move,
        "min_confidence_stop": recognizer.min_confidence_stop,
        "min_margin_move": recognizer.min_margin_move,
    }
    if enrolments is None:
        out["move_threshold_sweep"] = _sweep(scored, recognizer.min_confidence_stop, recognizer.min_margin_move)
        out["no_margin_sweep"] = _sweep(scored, recognizer.min_confidence_stop, -math.inf)
    else:
        del out["min_confidence_move"]
        out["enrolment"] = {
            voice: {"min_confidence_move": round(e.min_confidence_move, 1),
                    "confused": sorted(c.value for c in e.confused)}
            for voice, e in sorted(enrolments.items())
        }
    return out


def _sweep(
    scored: list[tuple[str, str | None, float, float]], stop_threshold: float, min_margin: float
) -> dict[str, dict[str, int]]:
    """Counts at other ``min_confidence_move`` values (margin check at ``min_margin``), recounted."""
    out = {}
    for t in SWEEP:
        def accepted(cmd: str | None, conf: float, margin: float, t: float = t) -> bool:
            if cmd == "stop":
                return conf >= stop_threshold
            return cmd is not None and conf >= t and margin >= min_margin

        out[f"{t:g}"] = {
            "commands_correct": sum(e == c and accepted(c, v, m) for e, c, v, m in scored if e),
            "commands_confused": sum(e != c and accepted(c, v, m) for e, c, v, m in scored if e),
            "oog_accepted": sum(accepted(c, v, m) for e, c, v, m in scored if not e),
            "oog_accepted_moving": sum(c != "stop" and accepted(c, v, m) for e, c, v, m in scored if not e),
        }
    return out


def run(quick: bool, folder: Path = FIXTURES) -> dict[str, Any]:
    """The full fixture set (``quick``: every fourth file), fixed and enrolled.

    ``folder`` may be another set made by ``make_fixtures.sh`` (the development set).
    """
    from interfaces.voice import SphinxCommandRecognizer

    rows = load_manifest(folder)
    if quick:
        rows = rows[::4]
    fixed = evaluate(rows, folder)
    recognizer = SphinxCommandRecognizer()
    t0 = time.perf_counter()
    enrolments = enrol_voices(recognizer, folder / "enrolment")
    enrol_s = time.perf_counter() - t0
    enrolled = evaluate(rows, folder, recognizer, enrolments)
    return {"fixtures": str(folder.name), "utterances": len(rows), "enrolled": enrolled,
            "enrolment_s_per_voice": round(enrol_s / len(enrolments), 2), "fixed": fixed}
