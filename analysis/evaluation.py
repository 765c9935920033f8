"""Offline classifier evaluation: the paper's protocol behind Table I and Fig. 4.

Each participant is evaluated on their own windows, as in the paper (Section
IV-A): for every seed the participant's windows are shuffled and split 80 % /
20 % (stratified by intent, ``sklearn.model_selection.train_test_split``), an
unfitted classifier from :func:`interfaces.tactile.make_intent_classifier`
(seeded with the same seed) is fitted on the 80 % (its hyperparameter search
runs inside ``fit``, on those training windows only) and scored on the 20 %.

- A participant's accuracy is the mean over seeds.
- A method's score on a dataset is the mean and the sample standard deviation
  (``ddof=1``; NaN for one participant) of those per-participant accuracies.
- A recorded participant with too few windows of some intent for the split
  is left out, with the reason, by :func:`splittable` (a study may have been
  run with a small ``samples_per_intent``); the others are still evaluated.
- The aggregated confusion matrix sums the test-set confusion matrices of every
  participant and seed (rows true intent, columns predicted, labels 0..4), like
  the paper's Fig. 4 (which sums over participants).

Datasets are mappings ``participant id -> (X, y)`` with raw windows X of shape
(n, T, 11, 5) and int labels y (n,). :func:`load_calibration_sets` reads them
from a study folder (``docs/data-format.md``); the synthetic sets come from
:mod:`interfaces.tactile.skin`.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from sklearn.metrics import confusion_matrix
from sklearn.model_selection import train_test_split

from analysis.loading import StudyDataError
from interfaces.types import INTENT_LABELS

__all__ = [
    "PAPER_METHODS",
    "PAPER_TABLE_I",
    "CalibrationSets",
    "EvaluationResult",
    "MethodScore",
    "Participants",
    "evaluate_participants",
    "load_calibration_sets",
    "per_class_metrics",
    "split_problem",
    "splittable",
]

log = logging.getLogger(__name__)

Participants = Mapping[str, tuple[NDArray[np.floating], NDArray[np.integer]]]

#: The paper's methods in Table I's column order (factory names).
PAPER_METHODS: tuple[str, ...] = ("rbf-svm", "mlp", "mdcm", "cnn", "ck-svm")

#: The paper's Table I, (mean, std) per method: "simulated" and "real-world" rows.
PAPER_TABLE_I: dict[str, dict[str, tuple[float, float]]] = {
    "simulated": {
        "rbf-svm": (0.7708, 0.0579),
        "mlp": (0.7375, 0.0818),
        "mdcm": (0.7417, 0.0847),
        "cnn": (0.8125, 0.0209),
        "ck-svm": (0.9708, 0.0188),
    },
    "real-world": {
        "rbf-svm": (0.3708, 0.0219),
        "mlp": (0.3807, 0.0113),
        "mdcm": (0.5683, 0.1250),
        "cnn": (0.7599, 0.0782),
        "ck-svm": (0.9081, 0.0198),
    },
}

_N_CLASSES = len(INTENT_LABELS)


@dataclass(frozen=True)
class MethodScore:
    """One method on one dataset.

    Attributes
    ----------
    dataset : str
        Dataset name (a row of the table).
    kind : str
        ``"synthetic"``, ``"real-world"`` or ``"unknown"`` (recorded data whose
        ``simulated`` flag is missing).
    method : str
        Factory name of the method.
    participant_ids : tuple of str
    accuracies : ndarray of shape (n_participants, n_seeds)
        Test accuracy of every participant and seed.
    fit_seconds : ndarray of shape (n_participants, n_seeds)
        Wall time of each ``fit`` (hyperparameter search included), s.
    confusion : ndarray of shape (5, 5), int
        Summed test confusion (rows true, columns predicted, labels 0..4).
    """

    dataset: str
    kind: str
    method: str
    participant_ids: tuple[str, ...]
    accuracies: NDArray[np.float64]
    fit_seconds: NDArray[np.float64]
    confusion: NDArray[np.int64]

    @property
    def per_participant(self) -> NDArray[np.float64]:
        """Each participant's accuracy, mean over seeds, shape (n_participants,)."""
        means: NDArray[np.float64] = self.accuracies.mean(axis=1)
        return means

    @property
    def mean(self) -> float:
        """Mean of the per-participant accuracies."""
        return float(self.per_participant.mean())

    @property
    def std(self) -> float:
        """Sample std (ddof=1) of the per-participant accuracies; NaN for one participant (no spread to estimate)."""
        acc = self.per_participant
        return float(acc.std(ddof=1)) if acc.size > 1 else float("nan")


@dataclass(frozen=True)
class EvaluationResult:
    """Scores of several methods on one or more datasets.

    Attributes
    ----------
    scores : tuple of MethodScore
        In evaluation order (dataset, then method).
    seeds : tuple of int
    test_size : float
        Share of each participant's windows held out for testing.
    """

    scores: tuple[MethodScore, ...]
    seeds: tuple[int, ...]
    test_size: float

    def __add__(self, other: EvaluationResult) -> EvaluationResult:
        if (other.seeds, other.test_size) != (self.seeds, self.test_size):
            raise ValueError(
                f"cannot merge results of seeds {other.seeds!r}, test_size {other.test_size!r} "
                f"into seeds {self.seeds!r}, test_size {self.test_size!r}"
            )
        return EvaluationResult(self.scores + other.scores, self.seeds, self.test_size)

    def score(self, dataset: str, method: str) -> MethodScore:
        """The score of ``method`` on ``dataset``; KeyError if absent."""
        for s in self.scores:
            if (s.dataset, s.method) == (dataset, method):
                return s
        raise KeyError(f"no score for dataset {dataset!r}, method {method!r}")

    def table(self) -> pd.DataFrame:
        """One row per dataset x method, the columns of ``classification.csv``.

        Columns: dataset, kind, method, mean, std, n_participants, n_seeds,
        per_participant (``"id=accuracy;..."``, 4 decimals), fit_seconds_mean
        (mean wall time of one fit), fit_seconds_total.
        """
        rows = [
            {
                "dataset": s.dataset,
                "kind": s.kind,
                "method": s.method,
                "mean": s.mean,
                "std": s.std,
                "n_participants": len(s.participant_ids),
                "n_seeds": len(self.seeds),
                "per_participant": ";".join(
                    f"{pid}={acc:.4f}" for pid, acc in zip(s.participant_ids, s.per_participant, strict=True)
                ),
                "fit_seconds_mean": float(s.fit_seconds.mean()),
                "fit_seconds_total": float(s.fit_seconds.sum()),
            }
            for s in self.scores
        ]
        return pd.DataFrame(rows, columns=[
            "dataset", "kind", "method", "mean", "std", "n_participants", "n_seeds",
            "per_participant", "fit_seconds_mean", "fit_seconds_total",
        ])


def per_class_metrics(confusion: NDArray[np.integer]) -> pd.DataFrame:
    """Counts with per-class support, precision and recall.

    Parameters
    ----------
    confusion : ndarray of shape (5, 5)
        Rows true intent, columns predicted, labels 0..4.

    Returns
    -------
    DataFrame
        Index: intent names (true class). Columns: the counts predicted as each
        intent (``pred_<intent>``), ``support`` (row sum), ``recall`` (diagonal
        / row sum) and ``precision`` (diagonal / column sum) of that intent; NaN
        where the denominator is 0.
    """
    counts = np.asarray(confusion, dtype=np.int64)
    names = [str(i) for i in INTENT_LABELS]
    if counts.shape != (len(names), len(names)):
        raise ValueError(f"confusion must be {len(names)} x {len(names)}, got shape {counts.shape!r}")
    diag = np.diag(counts).astype(float)
    rows, cols = counts.sum(axis=1), counts.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        recall = np.where(rows > 0, diag / rows, np.nan)
        precision = np.where(cols > 0, diag / cols, np.nan)
    frame = pd.DataFrame(counts, index=pd.Index(names, name="true"), columns=[f"pred_{n}" for n in names])
    frame["support"] = rows
    frame["recall"] = recall
    frame["precision"] = precision
    return frame


def split_problem(X: NDArray[np.floating], y: NDArray[np.integer], test_size: float = 0.2) -> str:
    """Why a participant's windows cannot be split for the evaluation, or ``""``.

    The stratified split needs at least one test window and three training
    windows (for the cross-validation inside ``fit``) of every intent present.
    """
    labels, counts = np.unique(np.asarray(y), return_counts=True)
    if labels.size == 0:
        return "no windows"
    if counts.min() * test_size < 1 or counts.min() * (1 - test_size) < 3:
        return (f"{counts.min()} windows of intent {int(labels[counts.argmin()])} "
                f"are too few for a stratified {1 - test_size:.0%}/{test_size:.0%} split with CV inside")
    return ""


def splittable(
    participants: Participants, test_size: float = 0.2
) -> tuple[dict[str, tuple[NDArray[np.floating], NDArray[np.integer]]], dict[str, str]]:
    """The participants whose windows can be split, and why each other one cannot.

    Returns
    -------
    kept : dict of str to (X, y)
        In the input order.
    excluded : dict of str to str
        Participant id -> :func:`split_problem`'s reason.
    """
    kept, excluded = {}, {}
    for pid, (X, y) in participants.items():
        problem = split_problem(X, y, test_size)
        if problem:
            excluded[pid] = problem
        else:
            kept[pid] = (X, y)
    return kept, excluded


def _check_participant(pid: str, X: NDArray[np.floating], y: NDArray[np.integer], test_size: float) -> None:
    X, y = np.asarray(X), np.asarray(y)
    if X.ndim != 4 or y.shape != (len(X),):
        raise ValueError(
            f"participant {pid!r}: expected X (n, T, rows, cols) and y (n,), got {X.shape!r} and {y.shape!r}"
        )
    labels = np.unique(y)
    if not set(labels.tolist()) <= set(range(_N_CLASSES)):
        raise ValueError(f"participant {pid!r}: labels {labels.tolist()!r} are not all in 0..4")
    problem = split_problem(X, y, test_size)
    if problem:
        raise ValueError(f"participant {pid!r}: {problem}")


def evaluate_participants(
    participants: Participants,
    methods: Sequence[str],
    seeds: Sequence[int],
    *,
    dataset: str,
    kind: str,
    test_size: float = 0.2,
    progress: Callable[[str, str, str, int], None] | None = None,
) -> EvaluationResult:
    """Evaluate ``methods`` on each participant's own windows (see the module doc).

    Parameters
    ----------
    participants : mapping of str to (X, y)
        Per participant: raw windows X (n, T, 11, 5) and int labels y (n,) 0..4.
    methods : sequence of str
        Factory names (:func:`interfaces.tactile.factory.methods`).
    seeds : sequence of int
        One shuffled split and one seeded classifier per seed.
    dataset : str
        Name of the dataset (the table's row).
    kind : str
        ``"synthetic"``, ``"real-world"`` or ``"unknown"``; shown beside the name.
    test_size : float
        Held-out share (0.2 in the paper).
    progress : callable, optional
        Called after each fit with (dataset, method, participant id, seed).

    Returns
    -------
    EvaluationResult
        One :class:`MethodScore` per method.

    Raises
    ------
    ValueError
        An unknown method, no participants, no seeds, or a participant's data
        of the wrong shape or too small to split.

    Notes
    -----
    Linear-algebra thread pools are limited to one thread while it runs: the
    matrices are small, and extra threads only add contention on a shared
    machine (measured: 5-10x slower fits under load).
    """
    from threadpoolctl import threadpool_limits

    from interfaces.tactile.factory import make_intent_classifier
    from interfaces.tactile.factory import methods as known_methods

    unknown = [m for m in methods if m not in known_methods()]
    if unknown:
        raise ValueError(f"unknown method(s) {unknown!r}; expected some of {', '.join(known_methods())}")
    if not participants:
        raise ValueError(f"dataset {dataset!r} has no participants")
    if not seeds:
        raise ValueError("need at least one seed")
    for pid, (X, y) in participants.items():
        _check_participant(pid, X, y, test_size)
    pids = tuple(participants)
    scores = []
    with threadpool_limits(1):
        for method in methods:
            acc = np.zeros((len(pids), len(seeds)))
            fit_s = np.zeros_like(acc)
            total = np.zeros((_N_CLASSES, _N_CLASSES), dtype=np.int64)
            for i, pid in enumerate(pids):
                X, y = participants[pid]
                for j, seed in enumerate(seeds):
                    X_tr, X_te, y_tr, y_te = train_test_split(
                        np.asarray(X), np.asarray(y), test_size=test_size, stratify=y, random_state=seed
                    )
                    model = make_intent_classifier(method, random_state=seed)
                    start = time.perf_counter()
                    model.fit(X_tr, y_tr)
                    fit_s[i, j] = time.perf_counter() - start
                    pred = model.predict(X_te)
                    acc[i, j] = float(np.mean(pred == y_te))
                    total += confusion_matrix(y_te, pred, labels=range(_N_CLASSES))
                    log.info("%s %s %s seed %d: accuracy %.4f, fit %.2f s", dataset, method, pid, seed,
                             acc[i, j], fit_s[i, j])
                    if progress is not None:
                        progress(dataset, method, pid, seed)
            scores.append(MethodScore(dataset, kind, method, pids, acc, fit_s, total))
    return EvaluationResult(tuple(scores), tuple(int(s) for s in seeds), float(test_size))


@dataclass(frozen=True)
class CalibrationSets:
    """The calibration windows of a study folder.

    Attributes
    ----------
    participants : dict of str to (X, y)
        ``sub-<ID>`` -> windows (n, T, 11, 5) float and labels (n,) int.
    kind : str
        ``"real-world"`` when the study says ``simulated: false`` and no
        participant's report says otherwise; ``"synthetic"`` when any says
        ``simulated: true``; ``"unknown"`` when nothing says.
    source : Path
        The study folder.
    """

    participants: dict[str, tuple[NDArray[np.float64], NDArray[np.int64]]]
    kind: str
    source: Path


def _simulated_flag(path: Path) -> bool | None:
    if not path.is_file():
        return None
    try:
        value = json.loads(path.read_text()).get("simulated")
    except (OSError, json.JSONDecodeError, AttributeError) as exc:
        raise StudyDataError(f"{path}: not a JSON object: {exc}") from exc
    if value is not None and not isinstance(value, bool):
        raise StudyDataError(f"{path}: 'simulated' is {value!r}, expected true or false")
    return value


def load_calibration_sets(study_dir: str | Path) -> CalibrationSets:
    """Read every ``sub-<ID>/calib/sub-<ID>_calib-windows.npz`` of a study folder.

    Parameters
    ----------
    study_dir : str or Path
        A study folder as ``docs/data-format.md`` describes.

    Returns
    -------
    CalibrationSets
        Participants sorted by id; ``kind`` from the ``simulated`` flags of
        ``dataset_description.json`` and the ``sub-<ID>_calib-report.json``
        files.

    Raises
    ------
    StudyDataError
        The folder does not exist, holds no calibration windows, or a file is
        unreadable or of the wrong shape (the message names the file).
    """
    root = Path(study_dir)
    if not root.is_dir():
        raise StudyDataError(f"study folder {str(root)!r} does not exist")
    flags = [_simulated_flag(root / "dataset_description.json")]
    participants: dict[str, tuple[NDArray[np.float64], NDArray[np.int64]]] = {}
    for path in sorted(root.glob("sub-*/calib/sub-*_calib-windows.npz")):
        pid = path.parent.parent.name
        if path.name != f"{pid}_calib-windows.npz":
            raise StudyDataError(f"{path}: file name does not match its participant folder {pid!r}")
        try:
            with np.load(path, allow_pickle=False) as data:
                X, y = np.asarray(data["X"], dtype=np.float64), np.asarray(data["y"])
        except (OSError, ValueError, KeyError) as exc:
            raise StudyDataError(f"{path}: expected an .npz with arrays 'X' and 'y': {exc}") from exc
        if X.ndim != 4 or X.shape[2:] != (11, 5) or y.shape != (len(X),):
            raise StudyDataError(f"{path}: X {X.shape!r} and y {y.shape!r}, expected (n, T, 11, 5) and (n,)")
        if not np.issubdtype(y.dtype, np.integer) or not np.isin(y, np.arange(_N_CLASSES)).all():
            raise StudyDataError(f"{path}: y must be int labels 0..4, got values {np.unique(y).tolist()!r}")
        if not np.isfinite(X).all():
            raise StudyDataError(f"{path}: X contains NaN or inf")
        participants[pid] = (X, y.astype(np.int64))
        flags.append(_simulated_flag(path.with_name(f"{pid}_calib-report.json")))
    if not participants:
        raise StudyDataError(f"{root}: no sub-<ID>/calib/sub-<ID>_calib-windows.npz files")
    known = [f for f in flags if f is not None]
    kind = "synthetic" if any(known) else ("real-world" if known else "unknown")
    return CalibrationSets(participants, kind, root)
