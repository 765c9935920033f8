"""The responsive intent model (ours, not the paper's): what is held, and what just changed.

The paper's CK-SVM classifies whole one-second calibration windows, each
holding the hand before the press, its rise and under a second of hold; a
steady hold in use shows none of that, and its per-step accuracy on steady
holds falls well below the calibration's cross-validation
(docs/tactile-realtime.md, "Why the paper's model loses accuracy on
streams"). :class:`ResponsiveIntentModel` is trained on what the decoder
sees, from the same calibration recordings, and has two parts:

* the **hold classifier** (CK-SVM on the paper's four feature maps) looks at
  the last ``recent_samples`` (9 = 0.2 s) of the decoder window and says which
  intent is held. It is trained on every such sub-window inside each prompted
  recording that ends once the press is formed (``press_margin_samples`` =
  4 frames after it is half formed, found per recording against the hand
  before the prompt, so a slow or a quick participant alike), labelled with
  the prompted intent; earlier sub-windows show the hand before the press
  and are left out.
* the **change classifier** (CK-SVM on three maps: pressure added and pressure
  removed between the first ``reference_samples`` (18 = 0.4 s) and the last
  ``recent_samples`` of the decoder window, and the recent mean for context)
  says what the grasp changed to within the window: a command (its pressure
  appeared), ``release`` (a command's pressure went away: back to neutral) or
  ``none``. Its examples are composed from the recordings
  (:func:`~interfaces.tactile.stream_training.change_examples`): the hand just
  before the prompt against the end of the recording, the end against itself,
  the press taken away again, and every ordered pair of commands with one
  recording's press replaced by another's, rotated onto the first hand.

A press that looks like another intent in absolute terms (a light push on a
firm palm looks like neutral) still shows as a change, which is why the two
decide better together; the ``evidence`` output filter combines them.
Hyperparameters are chosen by grouped cross-validation (all windows made from
one recording stay in one fold); the same grouped folds give out-of-fold
margins, from which one temperature per classifier is fitted (log loss), so
``decision_function`` returns calibrated probabilities.

Training needs the calibration windows ``X`` (n, T, 11, 5) and, for the
change classifier's "before" frames, the ``lead_in`` frames just before each
prompt (cut from the raw calibration stream; the session's calibration passes
them). Without a lead-in the first 3 frames of each recording stand in for
the hand before the press (a quick press may already show in them).
"""

from __future__ import annotations

import logging
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar
from scipy.special import softmax
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.model_selection import StratifiedGroupKFold
from sklearn.pipeline import Pipeline
from sklearn.utils.validation import check_is_fitted

from interfaces.compat import Self
from interfaces.tactile.cksvm import CylindricalKernelSearchCV, CylindricalKernelSVC, SearchGrid
from interfaces.tactile.features import FeatureExtractor, MapStandardizer
from interfaces.tactile.stream_training import (
    CHANGE_LABELS,
    N_INTENTS,
    RecentWindow,
    TransitionFeatures,
    change_examples,
    check_windows,
    hold_subwindows,
    pairwise_margins,
    press_frames,
)

__all__ = ["RESPONSIVE_GRID", "ResponsiveIntentModel"]

log = logging.getLogger(__name__)

_FALLBACK_BEFORE = 3  # frames of a recording that stand for the hand before the press without a lead-in

#: The search grid of both classifiers (a subset of the paper's CK-SVM grid,
#: which keeps a calibration under a minute on 2 cores).
RESPONSIVE_GRID: SearchGrid = {
    "deltas": (1.0, 2.0, 4.0),
    "gamma_factors": (0.3, 1.0),
    "Cs": (1.0, 10.0),
}


def _fit_temperature(margins: NDArray[np.float64], y: NDArray[np.int64]) -> float:
    """The factor ``a`` minimising the log loss of ``softmax(a * margins)`` on out-of-fold margins."""

    def loss(a: float) -> float:
        p = softmax(a * margins, axis=1)[np.arange(len(y)), y]
        return float(-np.mean(np.log(np.maximum(p, 1e-12))))

    return float(minimize_scalar(loss, bounds=(0.05, 50.0), method="bounded").x)


def _search(random_state: int | None) -> CylindricalKernelSearchCV:
    return CylindricalKernelSearchCV(
        cv=5, random_state=random_state, decision_function_shape="ovo", **RESPONSIVE_GRID
    )


class ResponsiveIntentModel(ClassifierMixin, BaseEstimator):
    """Hold classifier + change classifier, trained on the calibration windows.

    Parameters
    ----------
    recent_samples : int
        Frames the hold classifier sees (the end of the decoder window; 9 =
        0.2 s at 45 Hz).
    reference_samples : int
        Frames at the start of the decoder window the change classifier
        compares with the recent frames (18 = 0.4 s).
    press_margin_samples : int
        Hold sub-windows of a command end at least this many frames (4 =
        0.09 s) after its press is half formed (:func:`~interfaces.tactile.stream_training.press_frames`,
        measured per recording against the hand before the prompt).
    first_end_samples : int
        Where no press is seen (neutral), sub-windows end at this frame or
        later (15 = 0.33 s after the prompt).
    hop_samples : int
        Spacing of the hold sub-windows' ends, frames.
    switches_per_pair : int
        Synthetic switch examples per ordered pair of commands.
    random_state : int or None
        Folds and the choice of switch examples.

    Attributes
    ----------
    hold_ : Pipeline
        RecentWindow -> FeatureExtractor -> MapStandardizer -> CK-SVM search.
    change_ : Pipeline
        TransitionFeatures -> MapStandardizer -> CK-SVM search.
    temperatures_ : tuple of float
        (hold, change) factors applied to the pairwise margins before the softmax.
    cv_accuracy_ : float
        Grouped out-of-fold accuracy of the hold classifier on its sub-windows.
    confusion_ : ndarray of shape (5, 5)
        Its out-of-fold confusion (rows true, columns predicted).
    change_cv_accuracy_ : float
        Grouped out-of-fold accuracy of the change classifier on its examples.
    n_hold_windows_, n_change_windows_ : int
    classes_ : ndarray, labels 0..4
    """

    n_scores: ClassVar[int] = N_INTENTS + len(CHANGE_LABELS)

    def __init__(
        self,
        recent_samples: int = 9,
        reference_samples: int = 18,
        press_margin_samples: int = 4,
        first_end_samples: int = 15,
        hop_samples: int = 6,
        switches_per_pair: int = 15,
        random_state: int | None = None,
    ) -> None:
        self.recent_samples = recent_samples
        self.reference_samples = reference_samples
        self.press_margin_samples = press_margin_samples
        self.first_end_samples = first_end_samples
        self.hop_samples = hop_samples
        self.switches_per_pair = switches_per_pair
        self.random_state = random_state

    @property
    def window_samples(self) -> int:
        """The shortest decoder window (frames) the model can score."""
        return int(self.recent_samples + self.reference_samples)

    def fit(self, X: ArrayLike, y: ArrayLike, lead_in: ArrayLike | None = None) -> Self:  # noqa: N803
        """Fit on calibration windows ``X`` (n, T, 11, 5), one prompted recording each, labels ``y`` 0..4.

        ``lead_in`` (n, L >= reference_samples, 11, 5), optional: the frames
        just before each prompt, on the same grid (from the raw calibration
        stream). The change classifier takes its "before" frames from them;
        without them, from the first 3 frames of each recording.
        """
        x = check_windows(X, 2 * self.recent_samples + self.reference_samples)
        labels = np.asarray(y, dtype=np.int64)
        if labels.shape != (x.shape[0],) or not set(labels.tolist()) <= set(range(N_INTENTS)):
            raise ValueError(f"labels must be {x.shape[0]} integers 0..4, got {labels!r}")
        rng = np.random.default_rng(self.random_state)
        before = self._before(x, lead_in)
        pressed = press_frames(x, labels, before, self.recent_samples)
        first_end = np.where(pressed > 0, pressed + self.press_margin_samples, self.first_end_samples)
        hw, hy, hg = hold_subwindows(x, labels, self.recent_samples, first_end, self.hop_samples)
        self.hold_ = Pipeline([
            ("recent", RecentWindow(self.recent_samples)),
            ("features", FeatureExtractor()),
            ("scale", MapStandardizer()),
            ("svm", _search(self.random_state)),
        ]).fit(hw, hy, svm__groups=hg)
        cw, cy, cg = change_examples(x, labels, before, self.recent_samples, rng, self.switches_per_pair)
        self.change_ = Pipeline([
            ("transition", TransitionFeatures(self.recent_samples, self.reference_samples)),
            ("scale", MapStandardizer()),
            ("svm", _search(self.random_state)),
        ]).fit(cw, cy, svm__groups=cg)
        hold_oof = self._out_of_fold(self.hold_, hw, hy, hg, N_INTENTS)
        change_oof = self._out_of_fold(self.change_, cw, cy, cg, len(CHANGE_LABELS))
        self.temperatures_ = (_fit_temperature(hold_oof, hy), _fit_temperature(change_oof, cy))
        predicted = hold_oof.argmax(axis=1)
        self.confusion_ = np.zeros((N_INTENTS, N_INTENTS), dtype=np.int64)
        np.add.at(self.confusion_, (hy, predicted), 1)
        self.cv_accuracy_ = float(np.mean(predicted == hy))
        self.change_cv_accuracy_ = float(np.mean(change_oof.argmax(axis=1) == cy))
        self.n_hold_windows_, self.n_change_windows_ = int(len(hy)), int(len(cy))
        self.classes_ = np.arange(N_INTENTS)
        log.info(
            "responsive model: hold CV %.3f on %d sub-windows, change CV %.3f on %d, temperatures %.2f / %.2f",
            self.cv_accuracy_, len(hy), self.change_cv_accuracy_, len(cy), *self.temperatures_,
        )
        return self

    def _before(self, x: NDArray[np.float64], lead_in: ArrayLike | None) -> NDArray[np.float64]:
        """The hand before each press: the lead-in's last frames, or the recording's first frames
        (cycled to ``reference_samples``) without a lead-in or where it shows the hand off the handle
        (its total pressure under half the recording's start)."""
        fallback = x[:, np.arange(self.reference_samples) % _FALLBACK_BEFORE]
        if lead_in is None:
            return fallback
        reference = check_windows(lead_in, self.reference_samples)
        before: NDArray[np.float64] = reference[:, -self.reference_samples :].copy()
        if before.shape[0] != x.shape[0] or before.shape[2:] != x.shape[2:]:
            raise ValueError(
                f"lead_in has shape {before.shape!r}: expected ({x.shape[0]}, L, {x.shape[2]}, {x.shape[3]})"
            )
        off = before.sum(axis=(2, 3)).mean(axis=1) < 0.5 * fallback.sum(axis=(2, 3)).mean(axis=1)
        before[off] = fallback[off]
        return before

    def _out_of_fold(
        self, pipe: Pipeline, X: NDArray[np.float64], y: NDArray[np.int64],  # noqa: N803
        groups: NDArray[np.int64], n_classes: int,
    ) -> NDArray[np.float64]:
        """Grouped out-of-fold pairwise margins with the searched hyperparameters (n, n_classes)."""
        maps = pipe[:-1].transform(X)
        best = pipe[-1].best_params_
        out = np.zeros((len(y), n_classes))
        folds = StratifiedGroupKFold(5, shuffle=True, random_state=self.random_state)
        for train, test in folds.split(maps, y, groups):
            svc = CylindricalKernelSVC(decision_function_shape="ovo", **best).fit(maps[train], y[train])
            margins = np.full((len(test), n_classes), -np.inf)
            margins[:, svc.classes_] = pairwise_margins(svc.decision_function(maps[test]), len(svc.classes_))
            out[test] = margins
        return np.maximum(out, -1e3)

    def _probabilities(self, pipe: Pipeline, X: ArrayLike, temperature: float, n: int) -> NDArray[np.float64]:  # noqa: N803
        margins = pairwise_margins(pipe.decision_function(X), n)
        probabilities: NDArray[np.float64] = softmax(temperature * margins, axis=1)
        return probabilities

    def decision_function(self, X: ArrayLike) -> NDArray[np.float64]:  # noqa: N803
        """Calibrated probabilities per decoder window, shape (n, 11).

        Columns 0..4: the hold classifier's probability of each intent (by
        label); columns 5..10: the change classifier's probability of each of
        :data:`CHANGE_LABELS`.
        """
        check_is_fitted(self, "temperatures_")
        x = check_windows(X, self.window_samples)
        hold = self._probabilities(self.hold_, x, self.temperatures_[0], N_INTENTS)
        change = self._probabilities(self.change_, x, self.temperatures_[1], len(CHANGE_LABELS))
        return np.concatenate([hold, change], axis=1)

    def predict(self, X: ArrayLike) -> NDArray[np.int64]:  # noqa: N803
        """The hold classifier's most probable intent per window, shape (n,)."""
        labels: NDArray[np.int64] = self.decision_function(X)[:, :N_INTENTS].argmax(axis=1)
        return labels
