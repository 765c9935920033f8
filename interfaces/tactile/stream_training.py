"""What the responsive model is trained on: windows cut and composed from the calibration recordings.

Used by :class:`~interfaces.tactile.responsive.ResponsiveIntentModel` (see its
module docstring for why). All windows are on the calibration's sample grid
(45 Hz): a recording ``x_i`` of one prompted intent is (T, rows, cols).

* :func:`hold_subwindows`: every short sub-window inside each recording once
  the press is formed (:func:`press_frames` finds when, against the hand
  before the prompt), labelled with the prompted intent;
* :func:`change_examples`: reference frames + recent frames, labelled with
  what changed between them (:data:`CHANGE_LABELS`);
* :class:`RecentWindow` and :class:`TransitionFeatures`: the scikit-learn
  steps that cut the same parts out of a decoder window at run time.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from interfaces.compat import Self
from interfaces.tactile.kernel import shifted_sq_distances

__all__ = [
    "CHANGE_LABELS",
    "RecentWindow",
    "TransitionFeatures",
    "change_examples",
    "hold_subwindows",
    "pairwise_margins",
    "press_frames",
]

#: Classes of the change classifier: the four commands (labels 0..3 as Intent),
#: then "release" (a command let go: the new intent is neutral) and "none".
CHANGE_LABELS: tuple[str, ...] = ("turn_left", "turn_right", "speed_up", "stop", "release", "none")
RELEASE, NONE = 4, 5
N_INTENTS = 5


def check_windows(X: ArrayLike, least: int) -> NDArray[np.float64]:  # noqa: N803
    x = np.asarray(X, dtype=np.float64)
    if x.ndim != 4 or x.shape[1] < least:
        raise ValueError(f"windows must have shape (n, T >= {least}, rows, cols), got shape {x.shape!r}")
    if not np.all(np.isfinite(x)):
        raise ValueError("windows contain NaN or inf")
    return x


class RecentWindow(TransformerMixin, BaseEstimator):
    """The last ``samples`` frames of each window: (n, T, r, c) -> (n, samples, r, c)."""

    def __init__(self, samples: int = 9) -> None:
        self.samples = samples

    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> Self:  # noqa: N803
        """Check ``X`` (nothing is learned)."""
        check_windows(X, self.samples)
        self.n_samples_ = int(self.samples)
        return self

    def transform(self, X: ArrayLike) -> NDArray[np.float64]:  # noqa: N803
        """Return the last ``samples`` frames of every window."""
        check_is_fitted(self, "n_samples_")
        return check_windows(X, self.n_samples_)[:, -self.n_samples_ :]


class TransitionFeatures(TransformerMixin, BaseEstimator):
    """What changed across a window: (n, T, r, c) -> (n, 3, r, c) maps.

    With ``b`` the mean of the first ``reference`` frames and ``a`` the mean
    of the last ``recent`` frames: channel 0 is ``max(a - b, 0)`` (pressure
    added), channel 1 ``max(b - a, 0)`` (pressure removed), channel 2 ``a``
    (where the hand is now). The three maps rotate together, so the
    cylindrical kernel compares them as one pattern.
    """

    def __init__(self, recent: int = 9, reference: int = 3) -> None:
        self.recent = recent
        self.reference = reference

    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> Self:  # noqa: N803
        """Check ``X`` (nothing is learned)."""
        check_windows(X, self.recent + self.reference)
        self.span_ = int(self.recent + self.reference)
        return self

    def transform(self, X: ArrayLike) -> NDArray[np.float64]:  # noqa: N803
        """Return the added / removed / recent maps, shape (n, 3, r, c)."""
        check_is_fitted(self, "span_")
        x = check_windows(X, self.span_)
        after = x[:, -self.recent :].mean(axis=1)
        before = x[:, : self.reference].mean(axis=1)
        change = after - before
        return np.stack([np.maximum(change, 0.0), np.maximum(-change, 0.0), after], axis=1)


def pairwise_margins(ovo: NDArray[np.floating], n_classes: int) -> NDArray[np.float64]:
    """Per-class margin from libsvm's pairwise decision values.

    Parameters
    ----------
    ovo : ndarray of shape (n, n_classes * (n_classes - 1) / 2)
        ``SVC(decision_function_shape="ovo")`` values, pairs (0,1), (0,2), ...,
        positive for the first class of the pair.
    n_classes : int

    Returns
    -------
    ndarray of shape (n, n_classes)
        ``m[:, c] = min over j != c`` of c's pairwise margin against j:
        positive only for the class that beats every other one.
    """
    values = np.asarray(ovo, dtype=np.float64)
    out = np.full((values.shape[0], n_classes), np.inf)
    k = 0
    for i in range(n_classes):
        for j in range(i + 1, n_classes):
            out[:, i] = np.minimum(out[:, i], values[:, k])
            out[:, j] = np.minimum(out[:, j], -values[:, k])
            k += 1
    return out


def press_frames(
    X: ArrayLike, y: ArrayLike, before: ArrayLike, recent: int, neutral: int = 4  # noqa: N803
) -> NDArray[np.int64]:
    """Per recording, the frame (1-based) by which the prompted press is half formed; 0 if none is seen.

    The press of recording ``i`` is ``p = mean(x_i[-recent:]) - mean(before_i)``;
    frame ``t`` is ``s(t) = <x_i[t] - mean(before_i), p> / <p, p>`` of the way
    there (0 before the press, 1 once it is held), averaged over three frames.
    The answer is the first frame with ``s >= 0.5``. Neutral recordings, and a
    press no larger than the difference between two neutral halves would be
    (``||p||`` under a third of the median press), give 0.
    """
    x = check_windows(X, recent)
    labels = np.asarray(y, dtype=np.int64)
    b = np.asarray(before, dtype=np.float64).mean(axis=1)
    press = x[:, -recent:].mean(axis=1) - b
    size = np.sqrt((press**2).sum(axis=(1, 2)))
    typical = np.median(size[labels != neutral]) if np.any(labels != neutral) else 0.0
    out = np.zeros(len(labels), dtype=np.int64)
    for i in np.flatnonzero((labels != neutral) & (size > typical / 3.0) & (size > 0)):
        share = np.einsum("tij,ij->t", x[i] - b[i], press[i]) / size[i] ** 2
        smooth = np.convolve(share, np.ones(3) / 3.0, mode="same")
        reached = np.flatnonzero(smooth >= 0.5)
        out[i] = int(reached[0]) + 1 if reached.size else 0
    return out


def hold_subwindows(
    X: ArrayLike, y: ArrayLike, samples: int, first_end: int | ArrayLike, hop: int  # noqa: N803
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Sub-windows of ``samples`` frames inside each prompted recording.

    Ends run back from the recording's last frame every ``hop`` frames down
    to frame ``first_end`` (1-based: a sub-window ending at frame ``e`` holds
    frames ``e - samples + 1 .. e``); ``first_end`` may be one frame per
    recording.

    Returns
    -------
    windows : ndarray of shape (m, samples, r, c)
    labels : ndarray of shape (m,), the recording's label
    groups : ndarray of shape (m,), the recording's index
    """
    x = check_windows(X, samples)
    labels = np.asarray(y, dtype=np.int64)
    firsts = np.broadcast_to(np.asarray(first_end, dtype=np.int64), labels.shape)
    windows: list[NDArray[np.float64]] = []
    out_y: list[int] = []
    groups: list[int] = []
    for i, first in enumerate(firsts):
        for e in range(x.shape[1], max(int(first), samples) - 1, -hop):
            windows.append(x[i, e - samples : e])
            out_y.append(int(labels[i]))
            groups.append(i)
    if not windows:
        raise ValueError(f"recordings of {x.shape[1]} frames hold no sub-window ending at frame >= {first_end!r}")
    return np.stack(windows), np.asarray(out_y, dtype=np.int64), np.asarray(groups, dtype=np.int64)


def _best_shift(a: NDArray[np.float64], b: NDArray[np.float64]) -> int:
    """The row shift s minimising ||a - roll(b, s)||^2 (both (rows, cols))."""
    sq = shifted_sq_distances(a[None, None], b[None, None])[:, 0, 0]
    return int(np.argmin(sq))


def change_examples(
    X: ArrayLike,  # noqa: N803
    y: ArrayLike,
    before: ArrayLike,
    recent: int,
    rng: np.random.Generator,
    per_pair: int = 15,
    neutral: int = 4,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Training windows (reference frames, then recent frames) for the change classifier.

    For recording ``i``: ``pre = before[i]`` (the hand before the press,
    R frames), ``held = x_i[-recent:]`` and ``press = mean(held) - mean(pre)``.

    * onset: ``pre + held`` -> the prompted command (``none`` for neutral);
    * steady: ``x_i[-R:] + held`` -> ``none`` (both parts after the press);
    * release: ``x_i[-R:] + (held - press)`` -> ``release``;
    * switch a -> b: ``x_i[-R:] + (held_i - press_i + roll(press_j, s))`` for
      ``per_pair`` random recordings i of a and j of b, ``s`` the cylindrical
      row shift that best aligns ``mean(pre_j)`` onto ``mean(pre_i)`` -> b.

    Parameters
    ----------
    X : array_like of shape (n, T, rows, cols)
        The recordings, T >= recent + R.
    y : array_like of shape (n,)
        Their labels 0..4.
    before : array_like of shape (n, R, rows, cols)
    recent : int
    rng : Generator
        Chooses the switch examples.
    per_pair : int
    neutral : int
        The label of neutral.

    Returns
    -------
    windows : ndarray of shape (m, R + recent, rows, cols)
    labels : ndarray of shape (m,), indices into :data:`CHANGE_LABELS`
    groups : ndarray of shape (m,), the recording each window's frames come from
    """
    pre = np.asarray(before, dtype=np.float64)
    reference = pre.shape[1] if pre.ndim == 4 else 0
    x = check_windows(X, recent + reference)
    labels = np.asarray(y, dtype=np.int64)
    if pre.ndim != 4 or pre.shape[0] != x.shape[0] or pre.shape[2:] != x.shape[2:] or reference < 1:
        raise ValueError(
            f"before must have shape ({x.shape[0]}, R >= 1, {x.shape[2]}, {x.shape[3]}), got {pre.shape!r}"
        )
    examples = _ChangeExamples()
    _add_own_examples(examples, x, labels, pre, recent, neutral)
    _add_switch_examples(examples, x, labels, pre, recent, rng, per_pair, neutral)
    return examples.arrays()


class _ChangeExamples:
    """Windows of the change classifier as they are composed, with their labels and source recordings."""

    def __init__(self) -> None:
        self.windows: list[NDArray[np.float64]] = []
        self.labels: list[int] = []
        self.groups: list[int] = []

    def add(self, first: NDArray[np.float64], last: NDArray[np.float64], label: int, group: int) -> None:
        """One window: ``first`` (R frames) then ``last`` (recent frames)."""
        self.windows.append(np.concatenate([first, last]))
        self.labels.append(label)
        self.groups.append(group)

    def arrays(self) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
        return np.stack(self.windows), np.asarray(self.labels, dtype=np.int64), np.asarray(self.groups, dtype=np.int64)


def _add_own_examples(
    out: _ChangeExamples, x: NDArray[np.float64], labels: NDArray[np.int64], pre: NDArray[np.float64],
    recent: int, neutral: int,
) -> None:
    """Each recording's steady, onset and release windows (see :func:`change_examples`)."""
    reference = pre.shape[1]
    held = x[:, -recent:]
    press = held.mean(axis=1) - pre.mean(axis=1)
    for i, label in enumerate(labels):
        out.add(x[i, -reference:], held[i], NONE, i)  # steady: the press is already held
        if label == neutral:
            out.add(pre[i], held[i], NONE, i)
            continue
        out.add(pre[i], held[i], int(label), i)
        out.add(x[i, -reference:], held[i] - press[i], RELEASE, i)


def _add_switch_examples(
    out: _ChangeExamples, x: NDArray[np.float64], labels: NDArray[np.int64], pre: NDArray[np.float64],
    recent: int, rng: np.random.Generator, per_pair: int, neutral: int,
) -> None:
    """``per_pair`` switch windows a -> b per ordered pair of commands (see :func:`change_examples`)."""
    reference = pre.shape[1]
    held = x[:, -recent:]
    press = held.mean(axis=1) - pre.mean(axis=1)
    commands = [c for c in range(N_INTENTS) if c != neutral]
    by_label = {c: np.flatnonzero(labels == c) for c in commands}
    for a in commands:
        for b in commands:
            if a == b or not by_label[a].size or not by_label[b].size:
                continue
            for i, j in zip(rng.choice(by_label[a], per_pair), rng.choice(by_label[b], per_pair), strict=True):
                s = _best_shift(pre[i].mean(axis=0), pre[j].mean(axis=0))
                switched = held[i] - press[i] + np.roll(press[j], s, axis=0)
                out.add(x[i, -reference:], switched, b, int(i))
