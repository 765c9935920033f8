"""The streaming decoder: tactile frames in, one filtered intent per step out.

A one-second window slides in 100 ms steps (the paper, Section III-B). The
sensor's rate drifts around 50 Hz, so each window is resampled by time, with
linear interpolation per taxel, to the ``window_samples`` (45) frames the
classifier was trained on. Each step runs the trained classifier (which
computes the features itself: it takes raw windows) and the output filter.

The decoder is pure and clock-driven: time comes only from the frames' stamps,
so the same object runs live and faster than real time.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from interfaces.tactile.output_filter import OutputFilter
from interfaces.types import INTENT_LABELS, Intent, TactileFrame

__all__ = ["DecoderStep", "IntentClassifier", "StreamModel", "StreamingDecoder", "check_model_fits", "resample_window"]

logger = logging.getLogger(__name__)

_SHAPE = (11, 5)


class IntentClassifier(Protocol):
    """A fitted classifier on raw windows (n, T, 11, 5) with labels 0..4."""

    def predict(self, X: Any) -> Any: ...


@runtime_checkable
class StreamModel(Protocol):
    """A classifier made for a score filter of its own (the responsive model).

    ``decision_function`` returns ``n_scores`` columns per window, the first
    five the probabilities of the intents by label; ``window_samples`` is
    the shortest decoder window it can score.
    """

    n_scores: int
    window_samples: int

    def predict(self, X: Any) -> Any: ...

    def decision_function(self, X: Any) -> Any: ...


@dataclass(frozen=True, slots=True)
class DecoderStep:
    """The outcome of one decoder step.

    Attributes
    ----------
    t : float
        Time of the window's last frame, s.
    raw : Intent
        The classifier's prediction for the window.
    emitted : Intent
        What the output filter let through.
    scores : ndarray of shape (n_scores,) or None
        Class scores by label (decision function or probabilities) when the
        filter uses them (the responsive model: 11 columns, see
        :class:`~interfaces.tactile.responsive.ResponsiveIntentModel`).
    buffer : tuple of Intent
        The filter's buffer after this step, oldest first.
    """

    t: float
    raw: Intent
    emitted: Intent
    scores: NDArray[np.float64] | None
    buffer: tuple[Intent, ...]


def check_model_fits(classifier: Any, output_filter: OutputFilter, window_samples: int) -> None:
    """Refuse a classifier and filter that do not work together, before any frame arrives.

    Raises
    ------
    ValueError
        If the filter reads more score columns than the classifier gives (a
        model calibrated for the paper's decoder under the ``evidence`` filter,
        or the other way round), or the window is too short for the model.
    """
    n_scores = classifier.n_scores if isinstance(classifier, StreamModel) else len(INTENT_LABELS)
    if output_filter.uses_scores and output_filter.n_scores != n_scores:
        raise ValueError(
            f"output filter {output_filter.name!r} reads {output_filter.n_scores} scores per step but the "
            f"model gives {n_scores}: calibrate with the protocol's [conditions.tactile] settings "
            "(model = 'responsive' goes with output_filter = 'evidence')"
        )
    if isinstance(classifier, StreamModel) and window_samples < classifier.window_samples:
        raise ValueError(
            f"decoder window_samples = {window_samples} is shorter than the {classifier.window_samples} "
            "frames the model needs"
        )


def resample_window(
    times: NDArray[np.float64], frames: NDArray[np.float64], end: float, window_s: float, n: int
) -> NDArray[np.float64]:
    """Resample frames by time onto ``n`` evenly spaced instants ending at ``end``.

    The instants are ``end - window_s + window_s * k / n`` for k = 1..n (so a
    45 Hz recording of one second is returned unchanged), interpolated
    linearly between the neighbouring frames.

    Parameters
    ----------
    times : ndarray of shape (m,)
        Increasing frame times, s; ``times[0] <= end - window_s + window_s / n``
        and ``times[-1] >= end``, m >= 2.
    frames : ndarray of shape (m, rows, cols)
    end : float
        Time of the last instant, s.
    window_s : float
        Window length, s.
    n : int
        Number of instants.

    Returns
    -------
    ndarray of shape (n, rows, cols)
    """
    grid = end - window_s + window_s * np.arange(1, n + 1) / n
    idx = np.clip(np.searchsorted(times, grid, side="right") - 1, 0, len(times) - 2)
    t0, t1 = times[idx], times[idx + 1]
    w = np.clip((grid - t0) / (t1 - t0), 0.0, 1.0)[:, None, None]
    f0 = frames[idx]
    return f0 + w * (frames[idx + 1] - f0)


class StreamingDecoder:
    """Sliding-window intent decoder.

    Parameters
    ----------
    classifier : IntentClassifier
        Fitted; ``predict`` on (1, window_samples, 11, 5) returns one label 0..4.
        When the filter uses scores, ``decision_function`` (or
        ``predict_proba``) supplies them and the label is their argmax.
    output_filter : OutputFilter
    window_s : float
        Window length, s.
    step_s : float
        Hop between steps, s.
    window_samples : int
        Frames per resampled window (the classifier's training length).
    max_gap_s : float
        A window with a hole longer than this between frames is not classified, s.
    """

    def __init__(
        self,
        classifier: IntentClassifier,
        output_filter: OutputFilter,
        *,
        window_s: float = 1.0,
        step_s: float = 0.1,
        window_samples: int = 45,
        max_gap_s: float = 0.2,
    ) -> None:
        for name, value in (("window_s", window_s), ("step_s", step_s), ("max_gap_s", max_gap_s)):
            if not (isinstance(value, int | float) and value > 0):
                raise ValueError(f"decoder {name}={value!r} must be a positive number of seconds")
        if isinstance(window_samples, bool) or not isinstance(window_samples, int) or window_samples < 2:
            raise ValueError(f"decoder window_samples={window_samples!r} must be an integer >= 2")
        self.classifier = classifier
        self.output_filter = output_filter
        self.window_s, self.step_s, self.max_gap_s = float(window_s), float(step_s), float(max_gap_s)
        self.window_samples = window_samples
        check_model_fits(classifier, output_filter, window_samples)
        self._use_scores = output_filter.uses_scores
        self._times: deque[float] = deque()
        self._frames: deque[NDArray[np.float64]] = deque()
        self._next_step: float | None = None
        self.skipped_steps = 0

    def reset(self) -> None:
        """Forget the buffered frames and the filter's history."""
        self._times.clear()
        self._frames.clear()
        self._next_step = None
        self.output_filter.reset()

    def push(self, frame: TactileFrame) -> DecoderStep | None:
        """Add a frame; run a step if one is due and the window is complete.

        Parameters
        ----------
        frame : TactileFrame
            Finite taxels of shape (11, 5); its time must be later than the
            previous frame's.

        Returns
        -------
        DecoderStep or None
            None when no step was due, or the window was not yet complete
            (start-up, or a hole longer than ``max_gap_s``).

        Raises
        ------
        ValueError
            Wrong shape, non-finite taxels or a time not after the previous frame.
        """
        taxels = np.asarray(frame.taxels, dtype=np.float64)
        t = float(frame.t)
        if taxels.shape != _SHAPE:
            raise ValueError(f"tactile frame has shape {taxels.shape!r}, expected {_SHAPE}")
        if not np.all(np.isfinite(taxels)) or not np.isfinite(t):
            raise ValueError(f"tactile frame at t={t!r} has non-finite values")
        if self._times and t <= self._times[-1]:
            raise ValueError(f"tactile frame time {t!r} is not after the previous frame's {self._times[-1]!r}")
        self._times.append(t)
        self._frames.append(taxels)
        first_needed = t - self.window_s + self.window_s / self.window_samples
        while len(self._times) > 2 and self._times[1] <= first_needed:
            self._times.popleft()
            self._frames.popleft()
        if self._next_step is None:
            self._next_step = self._times[0] + self.window_s
        if t < self._next_step:
            return None
        self._next_step += self.step_s
        if self._next_step <= t:
            self._next_step = t + self.step_s
        times = np.fromiter(self._times, dtype=np.float64, count=len(self._times))
        if times[0] > first_needed + 1e-9 or (np.diff(times).max() > self.max_gap_s):
            self.skipped_steps += 1
            return None
        window = resample_window(times, np.stack(self._frames), t, self.window_s, self.window_samples)
        return self._classify(t, window)

    def _classify(self, t: float, window: NDArray[np.float64]) -> DecoderStep:
        X = window[None]
        scores: NDArray[np.float64] | None = None
        if self._use_scores and hasattr(self.classifier, "decision_function"):
            scores = np.asarray(self.classifier.decision_function(X), dtype=np.float64).ravel()
        elif self._use_scores and hasattr(self.classifier, "predict_proba"):
            scores = np.asarray(self.classifier.predict_proba(X), dtype=np.float64).ravel()
        if scores is not None and scores.shape == (self.output_filter.n_scores,) and np.all(np.isfinite(scores)):
            classes = getattr(self.classifier, "classes_", np.arange(len(INTENT_LABELS)))
            raw = Intent.from_label(int(classes[int(np.argmax(scores[: len(INTENT_LABELS)]))]))
        else:
            raw = Intent.from_label(int(np.asarray(self.classifier.predict(X)).ravel()[0]))
            scores = None
        emitted = self.output_filter.update(raw, scores)
        return DecoderStep(t, raw, emitted, scores, self.output_filter.buffer)
