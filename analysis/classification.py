"""Each participant's calibration accuracy and the aggregated confusion matrix.

Two sources, said in the result: the calibration reports the study wrote
(``calib/sub-<ID>_calib-report.json``: the cross-validated accuracy and
confusion matrix computed at calibration time), or a fresh offline evaluation
of the recorded calibration windows with ``analysis.evaluation`` (the
baselines issue's code), which is what yields the real-world row of Table I.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from analysis.loading import Study, StudyDataError
from interfaces.types import INTENT_LABELS

__all__ = ["ClassificationSummary", "from_evaluation", "from_reports", "summarize_classification"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ClassificationSummary:
    """Per-participant accuracy and the summed confusion matrix.

    Attributes
    ----------
    per_participant : DataFrame
        participant_id, accuracy (0..1), n_windows, source (the file read); after an
        offline evaluation also calibration_accuracy (from the report).
    confusion : ndarray of shape (5, 5)
        Sum over participants; rows true intent, columns predicted, labels 0..4.
    labels : list of str
        Intent names in label order.
    method : str
        The classifier (``"ck-svm"`` unless the protocol says otherwise).
    source : str
        ``"calibration reports"``, or a description of the offline evaluation.
    excluded : dict of str to str
        Participants with windows left out of the offline evaluation, and why
        (too few windows of an intent for the split).
    """

    per_participant: pd.DataFrame
    confusion: NDArray[np.int64]
    labels: list[str]
    method: str
    source: str
    excluded: dict[str, str] = field(default_factory=dict)

    @property
    def mean_accuracy(self) -> float:
        """Mean of the per-participant accuracies."""
        return float(self.per_participant["accuracy"].mean())

    @property
    def std_accuracy(self) -> float:
        """Sample standard deviation of the per-participant accuracies (NaN for one)."""
        return float(self.per_participant["accuracy"].std(ddof=1))

    def confusion_frame(self) -> pd.DataFrame:
        """The confusion matrix as a labelled table (index true, columns predicted)."""
        return pd.DataFrame(self.confusion, index=self.labels, columns=self.labels).rename_axis(
            index="true", columns="predicted"
        )


def _report_path(study: Study, pid: str) -> Path:
    return study.root / pid / "calib" / f"{pid}_calib-report.json"


def from_reports(study: Study) -> ClassificationSummary | None:
    """Summary from the calibration reports; None when no participant has one.

    Raises
    ------
    StudyDataError
        A report is not JSON or its confusion matrix is not 5 x 5 counts.
    """
    rows = []
    total = np.zeros((len(INTENT_LABELS), len(INTENT_LABELS)), dtype=np.int64)
    for pid in study.participant_ids:
        path = _report_path(study, pid)
        if not path.exists():
            continue
        try:
            report = json.loads(path.read_text(encoding="utf-8"))
            confusion = np.asarray(report["confusion"], dtype=float)
            accuracy = float(report["accuracy"] if "accuracy" in report else report["cv_accuracy"])  # older reports
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise StudyDataError(
                f"{path}: expected JSON with 'accuracy' (or 'cv_accuracy') and 'confusion': {exc}"
            ) from exc
        if confusion.shape != total.shape or np.any(confusion < 0) or np.any(confusion % 1):
            raise StudyDataError(f"{path}: confusion of shape {confusion.shape} is not a 5 x 5 matrix of counts")
        if not 0.0 <= accuracy <= 1.0:
            raise StudyDataError(f"{path}: accuracy {accuracy!r} is not in 0..1")
        total += confusion.astype(np.int64)
        rows.append({"participant_id": pid, "accuracy": accuracy, "n_windows": int(confusion.sum()),
                     "source": path.name})
    if not rows:
        return None
    method = str(study.protocol.get("calibration", {}).get("method", "ck-svm"))
    return ClassificationSummary(pd.DataFrame(rows), total, [i.value for i in INTENT_LABELS], method,
                                 "calibration reports")


def from_evaluation(
    study: Study, *, seeds: tuple[int, ...] = (0,), test_size: float = 0.2
) -> ClassificationSummary | None:
    """Summary from a fresh offline evaluation of the recorded calibration windows.

    Uses ``analysis.evaluation`` (the paper's protocol: per participant, a
    stratified 80/20 split per seed, the classifier's own search inside ``fit``).
    The calibration-time accuracy from each report is kept beside it in
    ``calibration_accuracy``. None when no participant has windows.
    Participants whose windows are too few for the split are left out
    (``excluded`` says why); when that is everyone, the calibration reports
    are used instead.
    """
    from analysis.evaluation import evaluate_participants, load_calibration_sets, splittable

    if not any((study.root / pid / "calib" / f"{pid}_calib-windows.npz").exists() for pid in study.participant_ids):
        return None
    sets = load_calibration_sets(study.root)
    included = set(study.participant_ids)  # a withdrawn participant's windows stay out unless asked for
    kept, excluded = splittable({pid: data for pid, data in sets.participants.items() if pid in included}, test_size)
    for pid, reason in excluded.items():
        log.warning("%s: calibration windows not evaluated offline: %s", pid, reason)
    if not kept:
        reports = from_reports(study)
        return None if reports is None else replace(
            reports, source="calibration reports (no participant's windows allow the offline split)",
            excluded=excluded)
    method = str(study.protocol.get("calibration", {}).get("method", "ck-svm"))
    result = evaluate_participants(kept, [method], list(seeds), dataset=study.root.name,
                                   kind=sets.kind, test_size=test_size)
    score = result.score(study.root.name, method)
    reports = from_reports(study)
    calib = {} if reports is None else dict(zip(reports.per_participant["participant_id"],
                                                reports.per_participant["accuracy"], strict=True))
    per = pd.DataFrame({
        "participant_id": list(score.participant_ids),
        "accuracy": score.per_participant,
        "n_windows": [len(kept[pid][1]) for pid in score.participant_ids],
        "calibration_accuracy": [calib.get(pid, float("nan")) for pid in score.participant_ids],
        "source": [f"{pid}_calib-windows.npz" for pid in score.participant_ids],
    })
    source = (f"offline evaluation of the recorded calibration windows (analysis.evaluation: stratified "
              f"{1 - test_size:.0%}/{test_size:.0%} split, seeds {list(seeds)}, test-set confusion summed)")
    return ClassificationSummary(
        per, score.confusion.astype(np.int64), [i.value for i in INTENT_LABELS], method, source, excluded
    )


def summarize_classification(study: Study, *, evaluate: bool = True) -> ClassificationSummary | None:
    """The classification summary of a study.

    Parameters
    ----------
    evaluate : bool
        Re-evaluate the recorded calibration windows offline with
        ``analysis.evaluation`` (:func:`from_evaluation`; trains one classifier
        per participant, about 2 s each for the CK-SVM); otherwise read the
        calibration reports (:func:`from_reports`).
    """
    return from_evaluation(study) if evaluate else from_reports(study)
