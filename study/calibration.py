"""Calibration: prompt intent by intent, capture the windows, train the CK-SVM, accept or redo.

The flow (``[calibration]`` of the protocol gives every number)::

    for each intent, in the protocol's prompt order:
        "ready" countdown (countdown_s)
        samples_per_intent x ( "recording" window_s, then "rest" rest_between_samples_s )
    split = "paper" (Section III-B): shuffle, train make_intent_classifier(method) on 80 %
        (160 of 200, stratified by intent; its own hyperparameter search inside), score the other 40
    split = "nested-cv": train on all windows; cross-validate the whole training
        (cv_folds stratified folds, search inside each fold)
    show accuracy + per-class confusion -> accept, redo one intent's samples, or abort

Time is driven by the frames' own stamps, so the same code captures from the
real sensor in real time and from the simulated skin faster than real time.
Each recorded window is resampled by time to ``window_samples`` (45) frames
with the decoder's :func:`~interfaces.tactile.decoder.resample_window`.

Saved (``docs/data-format.md``): the windows (npz), the model (the tactile
layer's persistence) and the report (JSON), each written atomically.
"""

from __future__ import annotations

import io
import json
import logging
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from interfaces.types import INTENT_LABELS, Intent, TactileFrame, TactileSource
from study.errors import CalibrationError, StorageError
from study.protocol import CalibrationSpec
from study.storage import atomic_write, make_dirs, to_json

__all__ = [
    "CalibrationResult",
    "CalibrationUI",
    "HeadlessCalibrationUI",
    "RecordSlot",
    "capture_windows",
    "load_voice_enrolment",
    "prompt_timeline",
    "run_calibration",
    "save_voice_enrolment",
    "train_and_report",
]

log = logging.getLogger(__name__)


class RecordSlot(NamedTuple):
    """One recording in the prompt timeline, times relative to the first frame, s."""

    start: float
    end: float
    intent: Intent
    sample: int  # 1-based within its intent


def prompt_timeline(spec: CalibrationSpec, intents: Sequence[Intent] | None = None) -> list[RecordSlot]:
    """The recording slots, in order: per intent a countdown, then record/rest pairs.

    The simulated participant reads the same timeline to know what to do when.
    """
    out: list[RecordSlot] = []
    t = 0.0
    for intent in intents if intents is not None else spec.intents:
        t += spec.countdown_s
        for k in range(spec.samples_per_intent):
            out.append(RecordSlot(t, t + spec.window_s, intent, k + 1))
            t += spec.window_s + (spec.rest_between_samples_s if k < spec.samples_per_intent - 1 else 0.0)
    return out


def timeline_duration(spec: CalibrationSpec, intents: Sequence[Intent] | None = None) -> float:
    """Length of the prompt timeline, s (plus one frame of margin is the caller's)."""
    slots = prompt_timeline(spec, intents)
    return slots[-1].end if slots else 0.0


class CalibrationUI(Protocol):
    """What calibration needs from a screen (``study.ui.calibration_screen.CalibrationScreen``)."""

    def show_prompt(
        self, intent: str, *, stage: str, seconds_left: float, sample: int, total: int,
        intent_index: int | None = None, n_intents: int | None = None,
    ) -> list[str]: ...

    def ask_accept(
        self, accuracy: float, confusion: Any, *, labels: Sequence[str] | None = None, what: str = ...
    ) -> Any: ...


class _Decision(NamedTuple):
    action: str
    intent: str | None = None


@dataclass
class HeadlessCalibrationUI:
    """No window: prompts go to the log; the decision comes from ``decide``.

    Parameters
    ----------
    decide : callable, optional
        ``decide(accuracy, confusion, labels, attempt) -> (action, intent)``;
        default: accept.
    """

    decide: Callable[[float, NDArray[np.int64], Sequence[str], int], tuple[str, str | None]] | None = None
    attempt: int = 0
    prompts: list[tuple[str, str, int]] = field(default_factory=list)

    def show_prompt(self, intent: str, *, stage: str, seconds_left: float, sample: int, total: int,
                    intent_index: int | None = None, n_intents: int | None = None) -> list[str]:
        key = (str(getattr(intent, "value", intent)), stage, sample)
        if not self.prompts or self.prompts[-1] != key:
            self.prompts.append(key)
            log.debug("calibration prompt: %s %s %d/%d", *key, total)
        return []

    def ask_accept(self, accuracy: float, confusion: Any, *, labels: Sequence[str] | None = None,
                   what: str = "Accuracy") -> _Decision:
        self.attempt += 1
        names = list(labels) if labels is not None else [i.value for i in INTENT_LABELS]
        log.debug("calibration result: %s %.3f", what, accuracy)
        if self.decide is None:
            return _Decision("accept")
        action, intent = self.decide(accuracy, np.asarray(confusion), names, self.attempt)
        return _Decision(action, intent)


def capture_windows(
    frames: Iterator[TactileFrame] | TactileSource,
    spec: CalibrationSpec,
    ui: CalibrationUI,
    intents: Sequence[Intent] | None = None,
    *,
    redraw_s: float = 0.1,
) -> tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.float64]]:
    """Capture one window per recording slot from a frame stream.

    Parameters
    ----------
    frames : iterator of TactileFrame
        The sensor (or simulated skin); its stamps drive the prompts.
    spec : CalibrationSpec
    ui : CalibrationUI
        Called at every stage change and every ``redraw_s`` of frame time.
    intents : sequence of Intent, optional
        Only these (a redo); default all, in the protocol's order.

    Returns
    -------
    X : ndarray of shape (n, window_samples, 11, 5), float32
    y : ndarray of shape (n,), int64 labels 0..4
    t_start : ndarray of shape (n,), float64
        Stamp of each window's start, s (the sensor's clock).

    Raises
    ------
    CalibrationError
        If the stream ends early or the experimenter aborts.
    """
    from interfaces.tactile.decoder import resample_window

    slots = prompt_timeline(spec, intents)
    order = list(intents if intents is not None else spec.intents)
    n = spec.window_samples
    X = np.empty((len(slots), n, 11, 5), dtype=np.float32)
    y = np.empty(len(slots), dtype=np.int64)
    t_start = np.empty(len(slots), dtype=np.float64)
    it = iter(frames)
    t0: float | None = None
    i = 0
    times: list[float] = []
    buf: list[NDArray[np.float64]] = []
    last_draw = -np.inf
    prev: TactileFrame | None = None
    for frame in it:
        if t0 is None:
            t0 = frame.t
        rel = frame.t - t0
        slot = slots[i]
        recording = slot.start <= rel
        stage = "recording" if recording else ("ready" if slot.sample == 1 else "rest")
        left = (slot.end if recording else slot.start) - rel
        if frame.t - last_draw >= redraw_s or (recording and not times):
            last_draw = frame.t
            actions = ui.show_prompt(
                slot.intent.value, stage=stage, seconds_left=left, sample=slot.sample,
                total=spec.samples_per_intent, intent_index=order.index(slot.intent) + 1, n_intents=len(order),
            )
            if "abort" in actions:
                raise CalibrationError("calibration aborted by the experimenter")
        if recording:
            if not times and prev is not None:
                times.append(prev.t - t0)
                buf.append(np.asarray(prev.taxels, dtype=np.float64))
            times.append(rel)
            buf.append(np.asarray(frame.taxels, dtype=np.float64))
            if rel >= slot.end:
                window = resample_window(np.asarray(times), np.stack(buf), slot.end, spec.window_s, n)
                X[i], y[i], t_start[i] = window, slot.intent.label, t0 + slot.start
                times, buf = [], []
                i += 1
                if i == len(slots):
                    return X, y, t_start
        prev = frame
    raise CalibrationError(f"the tactile stream ended after {i} of {len(slots)} calibration windows")


def _confusion(y: NDArray[np.int64], pred: NDArray[np.int64]) -> NDArray[np.int64]:
    k = len(INTENT_LABELS)
    m = np.zeros((k, k), dtype=np.int64)
    np.add.at(m, (y, pred), 1)
    return m


def _hyperparameters(model: Any) -> dict[str, Any]:
    last = model[-1] if hasattr(model, "__getitem__") else model
    params = getattr(last, "best_params_", None)
    return {k: float(v) if isinstance(v, int | float) else v for k, v in (params or {}).items()}


def train_and_report(
    X: NDArray[np.floating], y: NDArray[np.int64], spec: CalibrationSpec, *, random_state: int | None = 0
) -> tuple[Any, dict[str, Any]]:
    """Fit the protocol's classifier and measure its accuracy the protocol's way (``spec.split``).

    ``"paper"``: the windows are shuffled and split 80 / 20, stratified by
    intent (``train_test_split(..., test_size=0.2, stratify=y,
    random_state=random_state)``, the split ``tacnav evaluate`` makes for
    seed ``random_state``); the classifier (its hyperparameter search inside
    ``fit``) is trained on the 80 % and is the model the session uses; the
    accuracy and confusion are those of the 20 % it never saw.
    ``"nested-cv"``: the model is fitted on all windows and the accuracy is
    ``spec.cv_folds``-fold stratified cross-validation of the whole training
    (search refitted inside each fold).

    Returns
    -------
    model : estimator
        The fitted classifier (on the 80 %, or on all windows).
    report : dict
        ``accuracy``, ``split``, ``accuracy_source`` (in words),
        ``confusion`` (5 x 5, rows true, cols predicted), ``per_class_recall``,
        ``hyperparameters``, ``grip_threshold``, ``method``, ``n_windows``,
        ``fit_s``; ``"paper"`` also ``n_train``, ``test_indices`` (into the
        saved windows); ``"nested-cv"`` also ``cv_folds``.
    """
    from sklearn.model_selection import StratifiedKFold, cross_val_predict, train_test_split

    from interfaces.tactile import make_intent_classifier
    from interfaces.tactile.controller import grip_threshold_from_calibration

    extra: dict[str, Any]
    t = time.perf_counter()
    if spec.split == "paper":
        index = np.arange(len(y))
        train, test = train_test_split(index, test_size=0.2, stratify=y, random_state=random_state)
        model = make_intent_classifier(spec.method, random_state=random_state).fit(X[train], y[train])
        fit_s = time.perf_counter() - t
        truth, pred = y[test], np.asarray(model.predict(X[test]), dtype=np.int64)
        source = f"test set of the paper's 80/20 split ({len(test)} windows the model never saw)"
        extra = {"n_train": int(len(train)), "test_indices": sorted(int(i) for i in test)}
    else:
        model = make_intent_classifier(spec.method, random_state=random_state).fit(X, y)
        fit_s = time.perf_counter() - t
        folds = StratifiedKFold(spec.cv_folds, shuffle=True, random_state=random_state)
        truth = y
        pred = np.asarray(cross_val_predict(make_intent_classifier(spec.method, random_state=random_state), X, y,
                                            cv=folds), dtype=np.int64)
        source = f"{spec.cv_folds}-fold cross-validation of the whole training (search inside each fold)"
        extra = {"cv_folds": spec.cv_folds}
    confusion = _confusion(truth, pred)
    totals = confusion.sum(axis=1)
    report = {
        "accuracy": float(np.trace(confusion) / confusion.sum()),
        "split": spec.split,
        "accuracy_source": source,
        "confusion": confusion.tolist(),
        "labels": [i.value for i in INTENT_LABELS],
        "per_class_recall": [float(confusion[k, k] / totals[k]) if totals[k] else None for k in range(len(totals))],
        "hyperparameters": _hyperparameters(model),
        "grip_threshold": float(grip_threshold_from_calibration(X)),
        "method": spec.method,
        "n_windows": int(len(y)),
        "fit_s": fit_s,
        **extra,
    }
    return model, report


@dataclass
class CalibrationResult:
    """A saved, accepted calibration."""

    X: NDArray[np.float32]
    y: NDArray[np.int64]
    t_start: NDArray[np.float64]
    model: Any
    report: dict[str, Any]
    paths: dict[str, Path]


def _persistence() -> tuple[Any, Any]:
    import interfaces.tactile as tactile

    save = getattr(tactile, "save_classifier", None)
    load = getattr(tactile, "load_classifier", None)
    if save is None or load is None:
        raise ImportError("interfaces.tactile has no save_classifier/load_classifier: cannot save the model")
    return save, load


def save_model(model: Any, path: Path) -> None:
    """Save with the tactile layer's persistence (atomic; it never overwrites a model)."""
    save, _ = _persistence()
    try:
        save(model, path)
    except OSError as exc:
        raise StorageError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from exc


def load_model(path: Path) -> Any:
    """Load a calibration model saved by :func:`save_model`."""
    _, load = _persistence()
    return load(path)


def save_voice_enrolment(enrolment: Any, path: Path) -> None:
    """Write a participant's :class:`~interfaces.voice.VoiceEnrolment` as JSON (atomic)."""
    atomic_write(path, to_json(enrolment.to_dict()) + "\n")


def load_voice_enrolment(path: Path) -> Any:
    """Read an enrolment written by :func:`save_voice_enrolment` (or ``tacnav voice enrol``).

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    ValueError
        If it is not an enrolment JSON file (the message names the bad field).
    """
    from interfaces.voice import VoiceEnrolment

    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"enrolment file {str(path)!r} not found") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{str(path)!r} is not an enrolment JSON file: {exc}") from exc
    return VoiceEnrolment.from_dict(data)


def run_calibration(
    open_source: Callable[[Sequence[Intent] | None], Iterator[TactileFrame] | TactileSource],
    spec: CalibrationSpec,
    ui: CalibrationUI,
    paths: dict[str, Path],
    *,
    simulated: bool,
    dry_run: bool = False,
    events: Callable[..., None] | None = None,
    dead_taxels: Callable[[], list[Any]] | None = None,
    random_state: int | None = 0,
    max_attempts: int = 6,
) -> CalibrationResult:
    """Capture, train, show, and redo intents until the experimenter accepts; then save.

    Parameters
    ----------
    open_source : callable
        ``open_source(intents)`` returns a frame stream for a capture of those
        intents (None = all); called again for a redo.
    spec : CalibrationSpec
    ui : CalibrationUI
    paths : dict
        ``windows``, ``model``, ``report`` file paths (``StudyLayout.calib_file``).
    simulated : bool
        Recorded in the report.
    dry_run : bool
        Recorded in the report (a dry run is also simulated).
    events : EventSink, optional
        Receives ``calibration`` events (captured, trained, redo, accepted).
    dead_taxels : callable, optional
        Returns the sensor's dead taxels for the report.

    Raises
    ------
    CalibrationError
        If the experimenter aborts, or no decision after ``max_attempts``.
    """
    sink = events or (lambda kind, **f: None)
    X, y, t_start = capture_windows(open_source(None), spec, ui)
    sink("calibration", step="captured", n_windows=int(len(y)))
    redos: list[str] = []
    for attempt in range(1, max_attempts + 1):
        model, report = train_and_report(X, y, spec, random_state=random_state)
        sink("calibration", step="trained", attempt=attempt, accuracy=report["accuracy"], split=spec.split)
        log.info("calibration attempt %d: accuracy %.3f (%s)", attempt, report["accuracy"], report["accuracy_source"])
        label = "Accuracy on the held-out 20 %" if spec.split == "paper" else "Cross-validated accuracy"
        decision = ui.ask_accept(report["accuracy"], np.asarray(report["confusion"]), labels=report["labels"],
                                 what=label)
        action, which = decision[0], decision[1]
        if action == "accept":
            break
        if action == "redo" and which is not None:
            intent = Intent(which)
            redos.append(intent.value)
            sink("calibration", step="redo", intent=intent.value)
            Xr, yr, tr = capture_windows(open_source([intent]), spec, ui, [intent])
            rows = np.flatnonzero(y == intent.label)
            X[rows], y[rows], t_start[rows] = Xr, yr, tr
            continue
        raise CalibrationError(f"calibration {action!r} by the experimenter")
    else:
        raise CalibrationError(f"calibration not accepted after {max_attempts} attempts")
    report.update(
        simulated=simulated or dry_run,
        dry_run=dry_run,
        dead_taxels=[list(map(int, d)) for d in (dead_taxels() if dead_taxels else [])],
        redone_intents=redos,
        window_s=spec.window_s,
        sample_rate_hz=spec.sample_rate_hz,
    )
    make_dirs(paths["windows"].parent)
    buf = io.BytesIO()
    np.savez(buf, X=X, y=y, t_start=t_start)
    atomic_write(paths["windows"], buf.getvalue())
    save_model(model, paths["model"])
    atomic_write(paths["report"], json.dumps(report, indent=2) + "\n")
    sink("calibration", step="accepted", accuracy=report["accuracy"], redone=redos)
    return CalibrationResult(X, y, t_start, model, report, dict(paths))
