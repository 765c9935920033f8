"""Calibration: prompt intent by intent, capture the windows, train, accept or redo.

The flow (``[calibration]`` of the protocol gives every number)::

    for each intent, in the protocol's prompt order:
        "ready" countdown (countdown_s)
        samples_per_intent x ( "recording" window_s, then "rest" rest_between_samples_s )
    train what the tactile decoder reads ([conditions.tactile].model):
        "paper": make_intent_classifier(method) (its own hyperparameter search inside), by split:
            split = "paper" (Section III-B): shuffle, train on 80 % (160 of 200, stratified by
                intent), score the other 40
            split = "nested-cv": train on all windows; cross-validate the whole training
                (cv_folds stratified folds, search inside each fold)
        "responsive": ResponsiveIntentModel on all windows and their lead-ins (split not read);
            scored by its hold classifier's grouped 5-fold out-of-fold predictions
    show accuracy + per-class confusion -> accept, redo one intent's samples, or abort

Capture (the prompt timeline, the windows, their lead-ins and the raw stream)
is :mod:`study.calibration_capture`; its names are re-exported here.

Saved (``docs/data-format.md``): the windows, lead-ins and the raw stream
(npz), the model (the tactile layer's persistence) and the report (JSON),
each written atomically.
"""

from __future__ import annotations

import io
import json
import logging
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from interfaces.types import INTENT_LABELS, Intent, TactileFrame, TactileSource
from study.calibration_capture import (
    CalibrationCapture,
    CalibrationUI,
    RecordSlot,
    capture_calibration,
    capture_windows,
    prompt_timeline,
    timeline_duration,
)
from study.errors import CalibrationError, StorageError
from study.protocol import CalibrationSpec
from study.storage import atomic_write, make_dirs, to_json

__all__ = [
    "CalibrationCapture",
    "CalibrationResult",
    "CalibrationUI",
    "HeadlessCalibrationUI",
    "RecordSlot",
    "capture_calibration",
    "capture_windows",
    "load_voice_enrolment",
    "prompt_timeline",
    "run_calibration",
    "save_voice_enrolment",
    "timeline_duration",
    "train_and_report",
]

log = logging.getLogger(__name__)

#: What the calibration screen calls the accuracy, by the report's ``split``.
_ACCURACY_LABELS = {
    "paper": "Accuracy on the held-out 20 %",
    "nested-cv": "Cross-validated accuracy",
    "grouped-cv": "Cross-validated accuracy (hold classifier)",
}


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
    X: NDArray[np.floating],  # noqa: N803
    y: NDArray[np.int64],
    spec: CalibrationSpec,
    *,
    random_state: int | None = 0,
    lead_in: NDArray[np.floating] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Train what the tactile decoder reads on the windows, with an honest accuracy.

    ``spec.tactile_model`` (the protocol's ``[conditions.tactile].model``)
    picks the model, and for the paper's model ``spec.split`` how it is
    trained and scored:

    * ``"paper"``, ``split = "paper"``: the windows are shuffled and split
      80 / 20, stratified by intent (``train_test_split(..., test_size=0.2,
      stratify=y, random_state=random_state)``, the split ``tacnav evaluate``
      makes for seed ``random_state``); ``make_intent_classifier(spec.method)``
      (its hyperparameter search inside ``fit``) is trained on the 80 % and is
      the model the session uses; the accuracy and confusion are those of the
      20 % it never saw.
    * ``"paper"``, ``split = "nested-cv"``: fitted on all windows; the accuracy
      is ``spec.cv_folds``-fold stratified cross-validation of the whole
      training (search refitted inside each fold).
    * ``"responsive"`` (``split`` is not read):
      :class:`~interfaces.tactile.responsive.ResponsiveIntentModel` on all
      windows and ``lead_in`` (the frames before each prompt; without them it
      uses each window's first frames). Its accuracy is the hold classifier's
      grouped 5-fold out-of-fold accuracy on its sub-windows (all sub-windows
      of one recording in one fold), with the hyperparameters its search chose
      on all of them; the report's ``split`` is ``"grouped-cv"``.

    Returns
    -------
    model : estimator
        The fitted model (on the 80 %, or on all windows);
        ``TactileController(config, model, grip_threshold=report["grip_threshold"])``
        runs it.
    report : dict
        ``accuracy``, ``split`` (``"paper"``, ``"nested-cv"`` or
        ``"grouped-cv"``), ``accuracy_source`` (in words), ``confusion``
        (5 x 5, rows true, cols predicted), ``per_class_recall``,
        ``hyperparameters``, ``grip_threshold``, ``method``, ``tactile_model``,
        ``n_windows``, ``fit_s`` (the final fit), ``train_s`` (with the
        scoring); split ``"paper"`` also ``n_train``, ``test_indices`` (into
        the saved windows); ``"nested-cv"`` and the responsive model also
        ``cv_folds``; the responsive model also ``cv_scope``,
        ``n_hold_windows``, ``change_cv_accuracy``, ``n_change_windows``,
        ``temperatures``, ``lead_in``.
    """
    t = time.perf_counter()
    if spec.tactile_model == "responsive":
        model, parts = _train_responsive(X, y, random_state, lead_in)
    elif spec.split == "paper":
        model, parts = _train_paper_split(X, y, spec, random_state)
    else:
        model, parts = _train_nested_cv(X, y, spec, random_state)
    report = _calibration_report(X, y, spec, parts)
    report["train_s"] = time.perf_counter() - t
    return model, report


def _calibration_report(
    X: NDArray[np.floating],  # noqa: N803
    y: NDArray[np.int64],
    spec: CalibrationSpec,
    parts: dict[str, Any],
) -> dict[str, Any]:
    """:func:`train_and_report`'s report but ``train_s``, from one training's ``parts`` (consumed)."""
    from interfaces.tactile.controller import grip_threshold_from_calibration

    confusion = np.asarray(parts.pop("confusion_array"))
    totals = confusion.sum(axis=1)
    return {
        "accuracy": float(np.trace(confusion) / confusion.sum()),
        "split": parts.pop("split"),
        "accuracy_source": parts.pop("accuracy_source"),
        "confusion": confusion.tolist(),
        "labels": [i.value for i in INTENT_LABELS],
        "per_class_recall": [float(confusion[k, k] / totals[k]) if totals[k] else None for k in range(len(totals))],
        "grip_threshold": float(grip_threshold_from_calibration(X)),
        "method": spec.method,
        "tactile_model": spec.tactile_model,
        "n_windows": int(len(y)),
        **parts,
    }


def _train_paper_split(
    X: NDArray[np.floating], y: NDArray[np.int64], spec: CalibrationSpec, random_state: int | None  # noqa: N803
) -> tuple[Any, dict[str, Any]]:
    """The paper's 80/20 split: train on the 80 %, score the 20 %."""
    from sklearn.model_selection import train_test_split

    from interfaces.tactile import make_intent_classifier

    train, test = train_test_split(np.arange(len(y)), test_size=0.2, stratify=y, random_state=random_state)
    t = time.perf_counter()
    model = make_intent_classifier(spec.method, random_state=random_state).fit(X[train], y[train])
    fit_s = time.perf_counter() - t
    pred = np.asarray(model.predict(X[test]), dtype=np.int64)
    return model, {
        "split": "paper",
        "accuracy_source": f"test set of the paper's 80/20 split ({len(test)} windows the model never saw)",
        "confusion_array": _confusion(y[test], pred),
        "hyperparameters": _hyperparameters(model),
        "fit_s": fit_s,
        "n_train": int(len(train)),
        "test_indices": sorted(int(i) for i in test),
    }


def _train_nested_cv(
    X: NDArray[np.floating], y: NDArray[np.int64], spec: CalibrationSpec, random_state: int | None  # noqa: N803
) -> tuple[Any, dict[str, Any]]:
    """Train on all windows; cross-validate the whole training (search inside each fold)."""
    from sklearn.model_selection import StratifiedKFold, cross_val_predict

    from interfaces.tactile import make_intent_classifier

    t = time.perf_counter()
    model = make_intent_classifier(spec.method, random_state=random_state).fit(X, y)
    fit_s = time.perf_counter() - t
    folds = StratifiedKFold(spec.cv_folds, shuffle=True, random_state=random_state)
    pred = cross_val_predict(make_intent_classifier(spec.method, random_state=random_state), X, y, cv=folds)
    return model, {
        "split": "nested-cv",
        "accuracy_source": f"{spec.cv_folds}-fold cross-validation of the whole training (search inside each fold)",
        "confusion_array": _confusion(y, np.asarray(pred, dtype=np.int64)),
        "hyperparameters": _hyperparameters(model),
        "fit_s": fit_s,
        "cv_folds": spec.cv_folds,
    }


def _train_responsive(
    X: NDArray[np.floating], y: NDArray[np.int64], random_state: int | None,  # noqa: N803
    lead_in: NDArray[np.floating] | None,
) -> tuple[Any, dict[str, Any]]:
    from interfaces.tactile.responsive import ResponsiveIntentModel

    t = time.perf_counter()
    model = ResponsiveIntentModel(random_state=random_state).fit(X, y, lead_in=lead_in)
    return model, {
        "split": "grouped-cv",
        "accuracy_source": ("the responsive model's hold classifier, grouped 5-fold out-of-fold on its "
                            f"{model.n_hold_windows_} sub-windows (each recording's in one fold)"),
        "fit_s": time.perf_counter() - t,
        "confusion_array": model.confusion_,
        "hyperparameters": {
            "hold": _hyperparameters(model.hold_), "change": _hyperparameters(model.change_),
        },
        "cv_folds": 5,
        "cv_scope": ("hold classifier, grouped 5-fold out-of-fold on its sub-windows, "
                     "hyperparameters from the search on all"),
        "n_hold_windows": model.n_hold_windows_,
        "change_cv_accuracy": model.change_cv_accuracy_,
        "n_change_windows": model.n_change_windows_,
        "temperatures": list(model.temperatures_),
        "lead_in": lead_in is not None,
    }


@dataclass
class CalibrationResult:
    """A saved, accepted calibration."""

    X: NDArray[np.float32]
    y: NDArray[np.int64]
    t_start: NDArray[np.float64]
    model: Any
    report: dict[str, Any]
    paths: dict[str, Path]


def save_model(model: Any, path: Path) -> None:
    """Save with the tactile layer's persistence (atomic; it never overwrites a model)."""
    from interfaces.tactile.persistence import save_classifier

    try:
        save_classifier(model, path)
    except OSError as exc:
        raise StorageError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from exc


def load_model(path: Path) -> Any:
    """Load a calibration model saved by :func:`save_model`."""
    from interfaces.tactile.persistence import load_classifier

    return load_classifier(path)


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


def _save_windows(
    path: Path, X: NDArray[np.float32], y: NDArray[np.int64], t_start: NDArray[np.float64],  # noqa: N803
    lead_in: NDArray[np.float32], window_capture: NDArray[np.int64], streams: Sequence[CalibrationCapture],
) -> None:
    """The windows, their lead-ins and every capture's raw stream in one npz (docs/data-format.md)."""
    buf = io.BytesIO()
    np.savez(
        buf, X=X, y=y, t_start=t_start, lead_in=lead_in, window_capture=window_capture,
        stream_t=np.concatenate([c.stream_t for c in streams]),
        stream_taxels=np.concatenate([c.stream_taxels for c in streams]),
        stream_capture=np.concatenate([np.full(len(c.stream_t), k, dtype=np.int64) for k, c in enumerate(streams)]),
    )
    atomic_write(path, buf.getvalue())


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
    windows = _Windows.first(capture_calibration(open_source(None), spec, ui))
    sink("calibration", step="captured", n_windows=int(len(windows.y)))
    model, report = _until_accepted(windows, open_source, spec, ui, sink, random_state, max_attempts)
    report.update(
        simulated=simulated or dry_run,
        dry_run=dry_run,
        dead_taxels=[list(map(int, d)) for d in (dead_taxels() if dead_taxels else [])],
        redone_intents=windows.redos,
        window_s=spec.window_s,
        sample_rate_hz=spec.sample_rate_hz,
    )
    X, y, t_start = windows.X, windows.y, windows.t_start
    make_dirs(paths["windows"].parent)
    _save_windows(paths["windows"], X, y, t_start, windows.lead_in, windows.window_capture, windows.streams)
    save_model(model, paths["model"])
    atomic_write(paths["report"], json.dumps(report, indent=2) + "\n")
    sink("calibration", step="accepted", accuracy=report["accuracy"], redone=windows.redos)
    return CalibrationResult(X, y, t_start, model, report, dict(paths))


@dataclass
class _Windows:
    """The calibration's windows so far: the first capture's, with each redone intent's replaced."""

    X: NDArray[np.float32]
    y: NDArray[np.int64]
    t_start: NDArray[np.float64]
    lead_in: NDArray[np.float32]
    window_capture: NDArray[np.int64]  # which capture (stream segment) each window is from
    streams: list[CalibrationCapture]
    redos: list[str] = field(default_factory=list)  # the redone intents, in order

    @classmethod
    def first(cls, capture: CalibrationCapture) -> _Windows:
        """The windows of the first capture (its arrays, not copies)."""
        return cls(capture.X, capture.y, capture.t_start, capture.lead_in,
                   np.zeros(len(capture.y), dtype=np.int64), [capture])

    def redo(self, intent: Intent, capture: CalibrationCapture) -> None:
        """Replace ``intent``'s windows (in place) by those of its new ``capture``."""
        self.redos.append(intent.value)
        rows = np.flatnonzero(self.y == intent.label)
        self.X[rows], self.y[rows] = capture.X, capture.y
        self.t_start[rows], self.lead_in[rows] = capture.t_start, capture.lead_in
        self.window_capture[rows] = len(self.streams)
        self.streams.append(capture)


def _until_accepted(
    windows: _Windows,
    open_source: Callable[[Sequence[Intent] | None], Iterator[TactileFrame] | TactileSource],
    spec: CalibrationSpec,
    ui: CalibrationUI,
    sink: Callable[..., None],
    random_state: int | None,
    max_attempts: int,
) -> tuple[Any, dict[str, Any]]:
    """Train and ask, redoing the intents the experimenter names, until accepted: the model and its report."""
    for attempt in range(1, max_attempts + 1):
        model, report = train_and_report(windows.X, windows.y, spec, random_state=random_state,
                                         lead_in=windows.lead_in)
        sink("calibration", step="trained", attempt=attempt, accuracy=report["accuracy"], split=report["split"])
        log.info("calibration attempt %d: accuracy %.3f (%s)", attempt, report["accuracy"], report["accuracy_source"])
        decision = ui.ask_accept(report["accuracy"], np.asarray(report["confusion"]), labels=report["labels"],
                                 what=_ACCURACY_LABELS[report["split"]])
        action, which = decision[0], decision[1]
        if action == "accept":
            return model, report
        if action == "redo" and which is not None:
            intent = Intent(which)
            sink("calibration", step="redo", intent=intent.value)
            windows.redo(intent, capture_calibration(open_source([intent]), spec, ui, [intent]))
            continue
        raise CalibrationError(f"calibration {action!r} by the experimenter")
    raise CalibrationError(f"calibration not accepted after {max_attempts} attempts")
