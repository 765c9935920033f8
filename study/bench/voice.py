"""Voice benchmark: offline recognition of the committed sets, with fixed thresholds and with enrolment.

Three sets, each reported on its own:

- ``committed``: ``tests/fixtures/voice/`` (5 voices, made by ``make_fixtures.sh``);
- ``heldout``: ``tests/fixtures/voice/heldout/`` (8 other voices, two recording
  conditions), made there by ``make_sets.py heldout --if-needed`` (espeak-ng;
  not committed, ignored by git). No constant was chosen on it;
- ``development``: the set every constant was chosen on, when the environment
  variable ``TACNAV_VOICE_DEV`` names a folder made by ``make_sets.py dev``
  (it is not committed).

Each file is decoded once, with its voice's enrolment (its ``enrolment/``
takes) applied, and three decisions are counted from the same scores:
``fixed`` (the protocol's thresholds), ``enrolled_thresholds`` (the
enrolment's threshold and confusable pairs only) and ``enrolled`` (with the
templates too: what a session uses; a voice whose enrolment fails keeps the
fixed thresholds and is listed in ``enrolment_failed``). Also: the ceiling (every grammar
hypothesis accepted), a per-voice and per-condition table, and, for sets with
digital-silence takes, how many decisions change when those takes get -50
dBFS noise or are played at -20 or -3 dBFS peak. Goals: >= 95 % of commands
right, 0 heard as another command, <= 1 in 8 out-of-grammar phrases accepted
as a moving command, and with enrolment no voice worse than fixed.
"""

from __future__ import annotations

import csv
import os
import statistics
import time
import zlib
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

FIXTURES = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "voice"
HELDOUT = FIXTURES / "heldout"
DEV_ENV = "TACNAV_VOICE_DEV"
MODES = ("fixed", "enrolled_thresholds", "enrolled")
#: What the clean (digital-silence) takes are also played as: name -> transform of their int16 samples.
VARIANTS: dict[str, Callable[[np.ndarray, str], np.ndarray]] = {
    "noise_-50dBFS": lambda x, name: x + np.random.default_rng(zlib.crc32(name.encode())).standard_normal(len(x))
    * 32767 * 10 ** (-50 / 20),
    "peak_-20dBFS": lambda x, name: x * (32767 * 10 ** (-20 / 20)) / max(1.0, float(np.abs(x).max())),
    "peak_-3dBFS": lambda x, name: x * (32767 * 10 ** (-3 / 20)) / max(1.0, float(np.abs(x).max())),
}


def load_manifest(folder: Path = FIXTURES) -> list[dict[str, str]]:
    """A set's manifest rows (file, expected, text, voice, speed_wpm[, condition, ...])."""
    path = folder / "manifest.csv"
    if not path.is_file():
        raise FileNotFoundError(f"voice fixtures not found: {str(path)!r} (run from a clone with tests/)")
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def enrol_voices(recognizer: Any, folder: Path) -> tuple[dict[str, Any], dict[str, str]]:
    """Each voice's :class:`~interfaces.voice.VoiceEnrolment` from an ``enrolment/`` folder's takes.

    Returns the enrolments (None for a voice whose enrolment failed: it keeps
    the fixed thresholds, as it would without one) and the failures' messages.
    """
    from interfaces.errors import RecognizerError
    from interfaces.types import Intent
    from interfaces.voice import enrol_pcm, read_wav_pcm16

    by_voice: dict[str, list[tuple[Intent, bytes]]] = {}
    for row in load_manifest(folder):
        by_voice.setdefault(row["voice"], []).append((Intent(row["prompted"]), read_wav_pcm16(folder / row["file"])))
    enrolments: dict[str, Any] = {}
    failed: dict[str, str] = {}
    for voice, takes in by_voice.items():
        try:
            enrolments[voice] = enrol_pcm(recognizer, takes)
        except RecognizerError as exc:
            enrolments[voice], failed[voice] = None, str(exc)
    return enrolments, failed


def _scores(result: Any) -> Any:
    from interfaces.voice import Scores, parse_command

    return Scores(parse_command(result.text), float(result.confidence), float(result.margin), result.runner_up)


def _decisions(result: Any, unadapted: Any, recognizer: Any, enrolment: Any) -> dict[str, str | None]:
    """The three modes' decisions: ``result`` recognised with the full enrolment applied (if any), ``unadapted``
    decoded with the unadapted model (the same as ``result`` without an enrolment or a transform)."""
    from interfaces.voice import decide

    thresholds_only = None if enrolment is None else replace(enrolment, templates={}, mllr=None)
    got = {
        "fixed": decide(_scores(unadapted), recognizer.fixed),
        "enrolled_thresholds": decide(_scores(unadapted), recognizer.fixed, thresholds_only, None),
        "enrolled": result.command,
    }
    return {mode: None if c is None else c.value for mode, c in got.items()}


def _pcm(path: Path, variant: str | None) -> bytes:
    from interfaces.voice import read_wav_pcm16

    pcm = read_wav_pcm16(path)
    if variant is None:
        return pcm
    x = VARIANTS[variant](np.frombuffer(pcm, dtype="<i2").astype(np.float64), path.name)
    return np.clip(np.round(x), -32768, 32767).astype("<i2").tobytes()


def _empty_counts() -> dict[str, Any]:
    return {"commands": 0, "ceiling": 0, "oog": 0,
            **{m: {"right": 0, "wrong": 0, "oog_accepted": 0, "oog_moving": 0} for m in MODES}}


def _count(counts: dict[str, Any], row: dict[str, str], heard: str | None, got: dict[str, str | None]) -> None:
    """Add one file: ``heard`` is the unadapted grammar pass's command."""
    if row["expected"]:
        counts["commands"] += 1
        counts["ceiling"] += heard == row["expected"]
        for m in MODES:
            counts[m]["right"] += got[m] == row["expected"]
            counts[m]["wrong"] += got[m] not in (None, row["expected"])
    else:
        counts["oog"] += 1
        for m in MODES:
            counts[m]["oog_accepted"] += got[m] is not None
            counts[m]["oog_moving"] += got[m] not in (None, "stop")


def _errors(row: dict[str, str], result: Any, got: dict[str, str | None]) -> list[str]:
    """One line per mode that got this file wrong (a missed or wrong command, an accepted phrase)."""
    out = []
    for m in MODES:
        if (row["expected"] and got[m] != row["expected"]) or (not row["expected"] and got[m] not in (None, "stop")):
            what = f"{row['expected']} ({row['file']})" if row["expected"] else f"{row['text']!r} ({row['voice']})"
            out.append(f"{m}: {what} -> {got[m]} (heard {result.text!r}, confidence {result.confidence:.1f}, "
                       f"margin {result.margin:.1f})")
    return out


def _heard(result: Any) -> str | None:
    from interfaces.voice import parse_command

    heard = parse_command(result.text)
    return None if heard is None else heard.value


def _recognise(recognizer: Any, enrolment: Any, pcm: bytes) -> tuple[Any, Any]:
    """(with the enrolment, with the unadapted model): decoded again only when the enrolment adapts the model."""
    recognizer.apply_enrolment(enrolment)
    result = recognizer.recognize_pcm(pcm)
    adapted = enrolment is not None and enrolment.mllr is not None
    return result, recognizer.recognize_pcm(pcm, adapted=False) if adapted else result


def evaluate_set(folder: Path, quick: bool = False) -> dict[str, Any]:
    """Decode one set (its commands, phrases and enrolment takes) and count every mode, per voice and condition."""
    from interfaces.voice import SphinxCommandRecognizer

    t0 = time.perf_counter()
    recognizer = SphinxCommandRecognizer()
    load_s = time.perf_counter() - t0
    rows = load_manifest(folder)
    rows = sorted(rows[::4] if quick else rows, key=lambda r: r["voice"])  # one voice's model at a time
    t0 = time.perf_counter()
    enrolments, enrolment_failed = enrol_voices(recognizer, folder / "enrolment")
    enrol_s = (time.perf_counter() - t0) / len(enrolments)
    total = _empty_counts()
    by_voice: dict[str, dict[str, Any]] = defaultdict(_empty_counts)
    by_condition: dict[str, dict[str, Any]] = defaultdict(_empty_counts)
    errors: list[str] = []
    latencies: list[float] = []
    template_s: list[float] = []
    decided: dict[str, dict[str, str | None]] = {}
    for row in rows:
        enrolment = enrolments[row["voice"]]
        pcm = _pcm(folder / row["file"], None)
        result, unadapted = _recognise(recognizer, enrolment, pcm)
        latencies.append(result.latency_s)
        if result.template is not None:  # the comparison with the templates again, timed on its own
            t0 = time.perf_counter()
            enrolment.match(pcm)
            template_s.append(time.perf_counter() - t0)
        got = decided[row["file"]] = _decisions(result, unadapted, recognizer, enrolment)
        for counts in (total, by_voice[row["voice"]], by_condition[row.get("condition", "as recorded")]):
            _count(counts, row, _heard(unadapted), got)
        errors += _errors(row, result, got)
    out: dict[str, Any] = {
        "folder": str(folder), "utterances": len(rows), "total": total,
        "per_voice": dict(sorted(by_voice.items())), "per_condition": dict(sorted(by_condition.items())),
        "errors": errors,
        "enrolment_failed": enrolment_failed,
        "voices_worse_enrolled_than_fixed": sorted(
            v for v, c in by_voice.items() if c["enrolled"]["right"] < c["fixed"]["right"]),
        "thresholds": {"fixed": {"min_confidence_move": recognizer.fixed.min_confidence_move,
                                 "min_confidence_stop": recognizer.fixed.min_confidence_stop,
                                 "min_margin_move": recognizer.fixed.min_margin_move},
                       "enrolled_min_confidence_move": {v: round(e.min_confidence_move, 1)
                                                        for v, e in sorted(enrolments.items()) if e is not None},
                       "adapted": sorted(v for v, e in enrolments.items() if e is not None and e.mllr is not None),
                       "confusable": {v: sorted("/".join(sorted(c.value for c in p)) for p in e.confusable)
                                      for v, e in sorted(enrolments.items()) if e is not None and e.confusable}},
        "latency_ms_median": round(1000 * statistics.median(latencies), 1),  # with the voice's enrolment
        "latency_ms_p90": round(1000 * statistics.quantiles(latencies, n=10, method="inclusive")[-1], 1)
        if len(latencies) > 1 else None,
        "templates_ms_median": round(1000 * statistics.median(template_s), 1) if template_s else None,
        "recognizer_load_s": round(load_s, 2),
        "enrolment_s_per_voice": round(enrol_s, 2),
    }
    clean = [r for r in rows if r.get("condition") == "clean"]
    if clean and not quick:
        out["digital_silence_and_level"] = _variants(folder, clean, recognizer, enrolments, decided)
    return out


def _variants(folder: Path, rows: list[dict[str, str]], recognizer: Any, enrolments: dict[str, Any],
              decided: dict[str, dict[str, str | None]]) -> dict[str, Any]:
    """Per variant of the clean takes: decisions that differ from the take as recorded, and commands right."""
    out = {}
    for variant in VARIANTS:
        changed = dict.fromkeys(MODES, 0)
        right = dict.fromkeys(MODES, 0)
        for row in rows:
            result, unadapted = _recognise(recognizer, enrolments[row["voice"]], _pcm(folder / row["file"], variant))
            got = _decisions(result, unadapted, recognizer, enrolments[row["voice"]])
            for m in MODES:
                changed[m] += got[m] != decided[row["file"]][m]
                right[m] += bool(row["expected"]) and got[m] == row["expected"]
        out[variant] = {"takes": len(rows), "decisions_changed": changed, "commands_right": right}
    out["as_recorded_commands_right"] = {
        m: sum(bool(r["expected"]) and decided[r["file"]][m] == r["expected"] for r in rows) for m in MODES}
    return out


def make_heldout() -> Path:
    """Make the held-out set in :data:`HELDOUT` unless it is there already, made by the same generator.

    Raises
    ------
    FileNotFoundError
        If espeak-ng, which renders it, is not installed.
    """
    import shutil
    import subprocess
    import sys

    if shutil.which("espeak-ng") is None:
        raise FileNotFoundError("espeak-ng not found: it makes the voice held-out set (apt-get install -y espeak-ng)")
    subprocess.run([sys.executable, str(FIXTURES / "make_sets.py"), "heldout", str(HELDOUT), "--if-needed"],
                   check=True, capture_output=True)
    return HELDOUT


def run(quick: bool) -> dict[str, Any]:
    """The committed and held-out sets (``quick``: every fourth file, no variants), and the development set if named."""
    out: dict[str, Any] = {"committed": evaluate_set(FIXTURES, quick), "heldout": evaluate_set(make_heldout(), quick)}
    dev = os.environ.get(DEV_ENV)
    out["development"] = evaluate_set(Path(dev), quick) if dev else {
        "skipped": f"set {DEV_ENV} to a folder made by tests/fixtures/voice/make_sets.py dev DIR"}
    return out
