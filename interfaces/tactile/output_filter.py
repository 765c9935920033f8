"""Output filters: the decoder's raw predictions in, the emitted intent out.

One prediction arrives per decoder step (every 100 ms). A filter sees it (and
the classifier's class scores, when it has them) and returns the intent the
controller acts on. ``neutral`` is the safe fallback: it stops turning and
keeps the current forward speed.

Filters by name (the protocol's ``output_filter`` key):

``unanimous``
    The paper's output buffer (Section III-B): keep the latest ``length`` (7)
    predictions; a command passes only when all of them agree, else neutral.
``asymmetric``
    Ours: a command passes when the latest ``votes[intent]`` predictions all
    agree on it. Fewer votes for ``stop`` (stopping late is the dangerous
    error); the full buffer for motion commands by default (``speed_up`` is
    the class the constant palm contact makes noisy, and each emitted
    speed_up accumulates).
``hysteresis``
    Ours: an exponential moving average of the class probabilities (softmax
    of the classifier's scores); a command is entered when its average rises
    above ``enter[intent]`` and held until it falls below ``exit``.
``evidence``
    Ours, for the responsive model: a forward filter over the held intent
    fed by the hold and change classifiers' calibrated probabilities
    (:mod:`interfaces.tactile.evidence`).
"""

from __future__ import annotations

import inspect
from collections import deque
from collections.abc import Mapping
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray
from scipy.special import softmax

from interfaces.tactile.evidence import EvidenceFilter
from interfaces.types import INTENT_LABELS, Intent

__all__ = [
    "OUTPUT_FILTERS",
    "AsymmetricFilter",
    "EvidenceFilter",
    "HysteresisFilter",
    "OutputFilter",
    "UnanimousFilter",
    "make_output_filter",
]


@runtime_checkable
class OutputFilter(Protocol):
    """Turns one raw prediction per decoder step into the emitted intent."""

    name: ClassVar[str]
    uses_scores: ClassVar[bool]  # True: the decoder passes the classifier's class scores
    n_scores: ClassVar[int]  # columns of the classifier's decision_function this filter reads

    def update(self, raw: Intent, scores: NDArray[np.floating] | None = None) -> Intent:
        """Take the step's raw prediction (and class scores (5,), if any); return the emitted intent."""
        ...

    def reset(self) -> None:
        """Forget all history (after a grip release, a fault, a new trial)."""
        ...

    @property
    def buffer(self) -> tuple[Intent, ...]:
        """Recent raw predictions, oldest first (for the experimenter console)."""
        ...


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"output filter parameter {name}={value!r} must be a positive integer")
    return int(value)


def _intent_map(name: str, mapping: Mapping[str, Any]) -> dict[Intent, Any]:
    if not isinstance(mapping, Mapping):
        raise ValueError(f"output filter parameter {name}={mapping!r} must be a table of intent -> value")
    out: dict[Intent, Any] = {}
    for key, value in mapping.items():
        try:
            out[Intent(key)] = value
        except ValueError:
            raise ValueError(
                f"output filter parameter {name} has key {key!r}, expected one of {[i.value for i in Intent]}"
            ) from None
    return out


class UnanimousFilter:
    """The paper's buffer: emit a command only when the last ``length`` predictions agree.

    Parameters
    ----------
    length : int
        Buffer length (the paper: 7).
    """

    name: ClassVar[str] = "unanimous"
    uses_scores: ClassVar[bool] = False
    n_scores: ClassVar[int] = len(INTENT_LABELS)

    def __init__(self, length: int = 7) -> None:
        self.length = _positive_int("length", length)
        self._buf: deque[Intent] = deque(maxlen=self.length)

    def update(self, raw: Intent, scores: NDArray[np.floating] | None = None) -> Intent:
        self._buf.append(Intent(raw))
        if len(self._buf) == self.length and all(p is self._buf[0] for p in self._buf):
            return self._buf[0]
        return Intent.NEUTRAL

    def reset(self) -> None:
        self._buf.clear()

    @property
    def buffer(self) -> tuple[Intent, ...]:
        return tuple(self._buf)


class AsymmetricFilter:
    """Emit ``c`` when the latest ``votes[c]`` predictions are all ``c``, else neutral.

    Parameters
    ----------
    length : int
        Buffer length (the most votes any intent may need).
    votes : mapping of intent name to int, optional
        Consecutive agreeing predictions needed per intent; missing intents
        need ``length``. Default: stop 4, everything else 7 (neutral 1): the
        paper's buffer for motion, a faster stop.
    """

    name: ClassVar[str] = "asymmetric"
    uses_scores: ClassVar[bool] = False
    n_scores: ClassVar[int] = len(INTENT_LABELS)
    DEFAULT_VOTES: ClassVar[dict[str, int]] = {
        "stop": 4, "turn_left": 7, "turn_right": 7, "speed_up": 7, "neutral": 1,
    }

    def __init__(self, length: int = 7, votes: Mapping[str, int] | None = None) -> None:
        self.length = _positive_int("length", length)
        if votes is None:  # the defaults, shortened to fit a short buffer
            votes = {k: min(v, self.length) for k, v in self.DEFAULT_VOTES.items()}
        given = _intent_map("votes", votes)
        self.votes: dict[Intent, int] = {}
        for intent in INTENT_LABELS:
            n = _positive_int(f"votes.{intent.value}", given.get(intent, self.length))
            if n > self.length:
                raise ValueError(
                    f"output filter parameter votes.{intent.value}={n!r} exceeds the buffer length {self.length}"
                )
            self.votes[intent] = n
        self._buf: deque[Intent] = deque(maxlen=self.length)
        self._run = 0

    def update(self, raw: Intent, scores: NDArray[np.floating] | None = None) -> Intent:
        raw = Intent(raw)
        self._run = self._run + 1 if self._buf and self._buf[-1] is raw else 1
        self._buf.append(raw)
        return raw if self._run >= self.votes[raw] else Intent.NEUTRAL

    def reset(self) -> None:
        self._buf.clear()
        self._run = 0

    @property
    def buffer(self) -> tuple[Intent, ...]:
        return tuple(self._buf)


class HysteresisFilter:
    """Probability smoothing with hysteresis.

    ``p_t = (1 - alpha) p_{t-1} + alpha q_t`` where ``q_t`` is the softmax of
    the step's scores times ``temperature`` (one-hot of the raw prediction
    when there are no scores). The emitted command ``c`` (non-neutral) starts
    when ``p[c] >= enter[c]`` and is kept while ``p[c] >= exit``; otherwise
    neutral. Non-finite scores count as a neutral step.

    Parameters
    ----------
    alpha : float
        Smoothing weight of the newest step, in (0, 1].
    enter : mapping of intent name to float, optional
        Entry threshold per command in [exit, 1]; default stop 0.6, turns
        0.45, speed_up 0.7 (tuned on simulated participants 201-204, not the
        benchmark's; see docs/tactile-realtime.md).
    exit : float
        Release threshold in [0, 1], at most every entry threshold.
    temperature : float
        Multiplies the scores before the softmax (> 0).
    length : int
        Raw predictions kept for :attr:`buffer` (display only).
    """

    name: ClassVar[str] = "hysteresis"
    uses_scores: ClassVar[bool] = True
    n_scores: ClassVar[int] = len(INTENT_LABELS)
    DEFAULT_ENTER: ClassVar[dict[str, float]] = {
        "stop": 0.6, "turn_left": 0.45, "turn_right": 0.45, "speed_up": 0.7,
    }

    def __init__(
        self,
        alpha: float = 0.25,
        enter: Mapping[str, float] | None = None,
        exit: float = 0.2,  # noqa: A002 - the natural name for the release threshold
        temperature: float = 1.5,
        length: int = 7,
    ) -> None:
        if not (isinstance(alpha, int | float) and 0.0 < alpha <= 1.0):
            raise ValueError(f"output filter parameter alpha={alpha!r} must be in (0, 1]")
        if not (isinstance(exit, int | float) and 0.0 <= exit <= 1.0):
            raise ValueError(f"output filter parameter exit={exit!r} must be in [0, 1]")
        if not (isinstance(temperature, int | float) and temperature > 0.0):
            raise ValueError(f"output filter parameter temperature={temperature!r} must be > 0")
        given = _intent_map("enter", self.DEFAULT_ENTER if enter is None else enter)
        if Intent.NEUTRAL in given:
            raise ValueError("output filter parameter enter.neutral is not allowed: neutral is the fallback")
        self.enter: dict[Intent, float] = {}
        for intent in INTENT_LABELS:
            if intent is Intent.NEUTRAL:
                continue
            value = given.get(intent, 1.0)
            if not (isinstance(value, int | float) and exit <= value <= 1.0):
                raise ValueError(
                    f"output filter parameter enter.{intent.value}={value!r} must be in [exit={exit!r}, 1]"
                )
            self.enter[intent] = float(value)
        self.alpha, self.exit, self.temperature = float(alpha), float(exit), float(temperature)
        self.length = _positive_int("length", length)
        self._buf: deque[Intent] = deque(maxlen=self.length)
        self._p: NDArray[np.float64] = np.zeros(len(INTENT_LABELS))
        self._held: Intent | None = None
        self.reset()

    def update(self, raw: Intent, scores: NDArray[np.floating] | None = None) -> Intent:
        raw = Intent(raw)
        self._buf.append(raw)
        q = np.zeros(len(INTENT_LABELS))
        if scores is None:
            q[raw.label] = 1.0
        else:
            s = np.asarray(scores, dtype=np.float64).ravel()
            if s.shape != (len(INTENT_LABELS),) or not np.all(np.isfinite(s)):
                q[Intent.NEUTRAL.label] = 1.0
            else:
                q = softmax(self.temperature * s)
        self._p = (1.0 - self.alpha) * self._p + self.alpha * q
        if self._held is not None and self._p[self._held.label] < self.exit:
            self._held = None
        best = INTENT_LABELS[int(np.argmax(self._p))]
        if best is not Intent.NEUTRAL and best is not self._held and self._p[best.label] >= self.enter[best]:
            self._held = best
        return Intent.NEUTRAL if self._held is None else self._held

    def reset(self) -> None:
        self._buf.clear()
        self._p = np.zeros(len(INTENT_LABELS))
        self._p[Intent.NEUTRAL.label] = 1.0
        self._held = None

    @property
    def probabilities(self) -> NDArray[np.float64]:
        """The smoothed class probabilities (5,), by label."""
        p: NDArray[np.float64] = self._p.copy()
        return p

    @property
    def buffer(self) -> tuple[Intent, ...]:
        return tuple(self._buf)


OUTPUT_FILTERS: dict[str, type[OutputFilter]] = {
    cls.name: cls for cls in (UnanimousFilter, AsymmetricFilter, HysteresisFilter, EvidenceFilter)
}


def make_output_filter(name: str, params: Mapping[str, Any] | None = None) -> OutputFilter:
    """Build the filter registered as ``name`` with keyword ``params``.

    Raises
    ------
    ValueError
        Unknown name (the valid ones are listed), unknown or bad parameter.
    """
    try:
        cls = OUTPUT_FILTERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"output filter {name!r} is not one of {sorted(OUTPUT_FILTERS)}") from None
    params = dict(params or {})
    allowed = set(inspect.signature(cls).parameters)
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise ValueError(f"output filter {name!r} has no parameter {unknown[0]!r}; expected one of {sorted(allowed)}")
    return cls(**params)
