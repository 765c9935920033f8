"""The ``evidence`` output filter (ours): a running belief over the held intent.

It reads the two calibrated classifiers of
:class:`~interfaces.tactile.responsive.ResponsiveIntentModel` at every decoder
step and keeps a posterior ``pi`` over the five intents (a forward filter of a
hidden Markov model whose state is the intent the participant holds):

* **prediction**: the held intent changes between steps with probability
  ``h``, to any other intent alike. ``h`` is ``steady_hazard`` when the change
  classifier says nothing changed and rises to ``change_hazard`` as its
  probability of "none" falls: ``h = steady + (change - steady) * (1 - p_none)``.
  So a steady grasp keeps the belief where it is (a press that looks like
  another intent in absolute terms cannot drift it), and a change lets the
  evidence move it at once.
* **update**: ``pi <- pi * hold(s) ** hold_weight * (change(s) + p_none) ** change_weight``,
  normalised. ``hold(s)`` is the hold classifier's probability of ``s`` (its
  steps overlap and its errors are correlated, hence the small weight);
  ``change(s)`` is the change classifier's probability that the grasp changed
  to ``s`` (``release`` counts for neutral); adding ``p_none`` makes a "nothing
  changed" step uninformative about which intent is held.
* **decision**: ``stop`` when ``pi[stop] >= enter.stop``; else the most
  believed command ``c`` when ``pi[c] >= enter.c`` (``exit`` while ``c`` is
  already being emitted) and this step's hold probability of ``c`` is at
  least ``veto`` (a window that clearly shows something else never moves the
  robot); else neutral. Stop needs the least belief and is checked first, so
  it wins every tie.
* **support** (onsets only): a motion command that is not already being
  emitted starts only when this step's hold probability of it is at least
  ``support`` times that of every other motion command (``support = 1``: the
  hold classifier ranks it first among the motion commands). The belief can
  move on the change classifier alone; this keeps a change misread as another
  command (a false ``speed_up`` while a turn is held) from moving the robot
  unless the window itself shows that command.

Scores that are missing, of the wrong size or not finite reset the belief to
uniform and give neutral.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from interfaces.types import INTENT_LABELS, Intent

__all__ = ["EvidenceFilter"]

_N = len(INTENT_LABELS)
_MOTION = (Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP)
#: change-classifier column -> intent label (release -> neutral); the last column is "none".
_CHANGE_TO_STATE = (Intent.TURN_LEFT.label, Intent.TURN_RIGHT.label, Intent.SPEED_UP.label,
                    Intent.STOP.label, Intent.NEUTRAL.label)


def _probability(name: str, value: Any, low: float = 0.0, high: float = 1.0) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
        raise ValueError(f"output filter parameter {name}={value!r} must be a number in [{low}, {high}]")
    return float(value)


class EvidenceFilter:
    """Forward filter over the held intent (see the module docstring).

    Parameters
    ----------
    enter : mapping of intent name to float, optional
        Posterior needed to emit each command, in (0.5, 1] for motion and
        (0, 1] for stop. Default: stop 0.4, turns and speed_up 0.97.
    hold_weight, change_weight : float
        Exponents of the hold and change classifiers' probabilities, in (0, 1]
        (less than 1: consecutive steps see overlapping windows, so their
        errors are not independent).
    steady_hazard, change_hazard : float
        Probability per step that the held intent changes when nothing
        changed / when the change classifier is sure something did;
        0 < steady <= change < 1.
    veto : float
        Smallest hold probability of a command, in this step's window, that
        still lets it be emitted, in [0, 1).
    support : float
        An onset of motion command ``c`` needs ``hold(c) >= support * hold(m)``
        for every other motion command ``m`` in this step's window, in
        [0, 10] (0: no such check; 1: ``c`` ranked first among them).
    exit : float
        A command being emitted goes on while its belief is at least this, in
        (0, the smallest motion ``enter``] (a little hysteresis: a doubtful
        window in a held command does not interrupt it).
    length : int
        Raw predictions kept for :attr:`buffer` (display only).
    """

    name: ClassVar[str] = "evidence"
    uses_scores: ClassVar[bool] = True
    n_scores: ClassVar[int] = 2 * _N + 1
    DEFAULT_ENTER: ClassVar[dict[str, float]] = {
        "stop": 0.4, "turn_left": 0.97, "turn_right": 0.97, "speed_up": 0.97,
    }
    _pi: NDArray[np.float64]
    _emitting: Intent

    def __init__(
        self,
        enter: Mapping[str, float] | None = None,
        hold_weight: float = 0.05,
        change_weight: float = 1.0,
        steady_hazard: float = 0.001,
        change_hazard: float = 0.1,
        veto: float = 0.01,
        support: float = 1.0,
        exit: float = 0.8,  # noqa: A002 - the natural name for the release threshold
        length: int = 7,
    ) -> None:
        given = dict(self.DEFAULT_ENTER if enter is None else enter)
        self.enter: dict[Intent, float] = {}
        for key in given:
            if key not in self.DEFAULT_ENTER:
                raise ValueError(
                    f"output filter parameter enter has key {key!r}, expected one of {sorted(self.DEFAULT_ENTER)}"
                )
        for intent in (*_MOTION, Intent.STOP):
            low = 0.5 if intent in _MOTION else 0.0
            value = given.get(intent.value, self.DEFAULT_ENTER[intent.value])
            if isinstance(value, bool) or not isinstance(value, int | float) or not low < value <= 1.0:
                raise ValueError(f"output filter parameter enter.{intent.value}={value!r} must be in ({low}, 1]")
            self.enter[intent] = float(value)
        self.hold_weight = _probability("hold_weight", hold_weight)
        self.change_weight = _probability("change_weight", change_weight)
        if self.hold_weight == 0.0 or self.change_weight == 0.0:
            raise ValueError("output filter parameters hold_weight and change_weight must be in (0, 1]")
        self.steady_hazard = _probability("steady_hazard", steady_hazard)
        self.change_hazard = _probability("change_hazard", change_hazard)
        if not 0.0 < self.steady_hazard <= self.change_hazard < 1.0:
            raise ValueError(
                f"output filter parameters steady_hazard={steady_hazard!r}, change_hazard={change_hazard!r}: "
                "expected 0 < steady_hazard <= change_hazard < 1"
            )
        self.exit = _probability("exit", exit)
        if not 0.0 < self.exit <= min(self.enter[c] for c in _MOTION):
            raise ValueError(
                f"output filter parameter exit={exit!r} must be in (0, the smallest motion enter threshold]"
            )
        self.veto = _probability("veto", veto)
        if self.veto >= 1.0:
            raise ValueError(f"output filter parameter veto={veto!r} must be in [0, 1)")
        self.support = _probability("support", support, high=10.0)
        if isinstance(length, bool) or not isinstance(length, int) or length < 1:
            raise ValueError(f"output filter parameter length={length!r} must be a positive integer")
        self.length = length
        self._buf: deque[Intent] = deque(maxlen=length)
        self.reset()

    def update(self, raw: Intent, scores: NDArray[np.floating] | None = None) -> Intent:
        """Take one step's scores (11,: hold probabilities, change probabilities); return the emitted intent."""
        self._buf.append(Intent(raw))
        s = None if scores is None else np.asarray(scores, dtype=np.float64).ravel()
        if s is None or s.shape != (self.n_scores,) or not np.all(np.isfinite(s)) or np.any(s < 0):
            self.reset_belief()
            return Intent.NEUTRAL
        hold, change = s[:_N], s[_N:]
        none = change[-1]
        hazard = self.steady_hazard + (self.change_hazard - self.steady_hazard) * (1.0 - min(none, 1.0))
        prior = (1.0 - hazard) * self._pi + hazard * (1.0 - self._pi) / (_N - 1)
        changed_to = np.zeros(_N)
        np.add.at(changed_to, list(_CHANGE_TO_STATE), change[:-1])
        pi = (
            prior
            * np.power(np.maximum(hold, 1e-12), self.hold_weight)
            * np.power(np.maximum(changed_to + none, 1e-12), self.change_weight)
        )
        total = pi.sum()
        if not np.isfinite(total) or total <= 0.0:
            self.reset_belief()
            return Intent.NEUTRAL
        pi = np.maximum(pi / total, 1e-6)
        self._pi = pi / pi.sum()
        return self._decide(hold)

    def _decide(self, hold: NDArray[np.float64]) -> Intent:
        if self._pi[Intent.STOP.label] >= self.enter[Intent.STOP]:
            self._emitting = Intent.STOP
            return Intent.STOP
        best = max(_MOTION, key=lambda c: self._pi[c.label])
        onset = best is not self._emitting
        needed = self.enter[best] if onset else self.exit
        ok = self._pi[best.label] >= needed and hold[best.label] >= self.veto
        if ok and onset:
            ok = all(hold[best.label] >= self.support * hold[m.label] for m in _MOTION if m is not best)
        self._emitting = best if ok else Intent.NEUTRAL
        return self._emitting

    def reset_belief(self) -> None:
        """Forget the belief (uniform over the intents), keep the display buffer."""
        self._pi = np.full(_N, 1.0 / _N)
        self._emitting = Intent.NEUTRAL

    def reset(self) -> None:
        """Forget everything (after a grip release, a fault, a new trial)."""
        self._buf.clear()
        self.reset_belief()

    @property
    def belief(self) -> NDArray[np.float64]:
        """The posterior over the intents (5,), by label."""
        out: NDArray[np.float64] = self._pi.copy()
        return out

    @property
    def buffer(self) -> tuple[Intent, ...]:
        return tuple(self._buf)
