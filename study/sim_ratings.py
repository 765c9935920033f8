"""The simulated participant's questionnaire answers: a documented synthetic model.

Ratings come from a model, not from people: a per-condition prior for each
item (chosen by us to reflect the paper's qualitative account, Section V-C:
voice tedious for large turns, the joystick physically demanding with a bottle
in hand, Tac-Nav the most natural), shifted by what happened in this simulated
trial (longer duration -> higher temporal demand and lower performance;
collisions, faults and timeouts -> higher frustration, lower performance),
plus a participant bias and item noise, rounded and clipped to the scale.
Differences between conditions in the demo's ratings are therefore put in by
this model; they are not evidence about the interfaces.

The priors are on the pilot's 1..10 scale in the pilot's wording; another
protocol's scale is reached linearly (0..100 in fives for the standard TLX:
``low + (x - 1) (high - low) / 9``, rounded to the step), and an item worded
the other way round (the TLX's performance runs from Perfect to Failure; the
pilot's asks "how successful") gets the mirrored prior. The NASA-TLX pairwise
comparisons pick, in each pair, the subscale with the higher expected
workload in that condition, with noise.

With a ``pace`` the simulated participant takes :data:`SECONDS_PER_RATING`
per item and :data:`SECONDS_PER_PAIR` per comparison of simulated time, so
a paced session spends time in its questionnaires as a person would.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from study.sim.model import ParticipantModel

if TYPE_CHECKING:
    from study.tlx_pairs import PairChoice

__all__ = [
    "QUESTIONNAIRE_PRIORS", "SECONDS_PER_PAIR", "SECONDS_PER_RATING", "Rater", "answer_pairs", "answer_questionnaire",
]

class Rater(Protocol):
    """What the answers use of the participant (:class:`study.participant_sim.SimulatedParticipant`)."""

    model: ParticipantModel
    rng: np.random.Generator
    rating_bias: float


SECONDS_PER_RATING = 3.0
"""Simulated time to read and answer one rating item, s."""
SECONDS_PER_PAIR = 2.0
"""Simulated time for one pairwise comparison, s."""


#: item -> condition -> prior mean on the raw 1..10 scale (see the module docstring).
QUESTIONNAIRE_PRIORS: dict[str, dict[str, float]] = {
    "mental": {"voice": 5.5, "joystick": 4.5, "tactile": 3.5},
    "physical": {"voice": 4.0, "joystick": 6.0, "tactile": 3.0},
    "temporal": {"voice": 5.0, "joystick": 3.5, "tactile": 4.0},
    "performance": {"voice": 6.0, "joystick": 6.0, "tactile": 7.5},
    "frustration": {"voice": 5.5, "joystick": 5.5, "tactile": 3.0},
    "intuitiveness": {"voice": 6.0, "joystick": 6.0, "tactile": 8.0},
    "effort": {"voice": 5.0, "joystick": 5.5, "tactile": 3.5},
}
#: Whether each prior's item is worded so that higher is worse (the pilot's ``inverted``).
_PRIOR_INVERTED: dict[str, bool] = {
    "mental": True, "physical": True, "temporal": True, "performance": False, "frustration": True,
    "intuitiveness": False, "effort": True,
}


def _prior(item: Any, condition: str) -> float:
    """The item's prior on 1..10 in the item's own wording (5.5 when the model has none)."""
    prior = QUESTIONNAIRE_PRIORS.get(item.key, {}).get(condition, 5.5)
    if _PRIOR_INVERTED.get(item.key, item.inverted) != item.inverted:
        prior = 11.0 - prior
    return prior


def _on_scale(value10: float, scale: tuple[int, int], step: int) -> int:
    lo, hi = scale
    value = lo + (value10 - 1.0) * (hi - lo) / 9.0
    return int(np.clip(lo + step * round((value - lo) / step), lo, hi))


def answer_questionnaire(
    items: Sequence[Any],
    scale: tuple[int, int],
    condition: str,
    outcome: Mapping[str, Any],
    participant: Rater,
    *,
    step: int = 1,
    reference_s: float = 150.0,
) -> dict[str, int]:
    """Synthetic ratings for one condition (see the module docstring).

    Parameters
    ----------
    items : sequence of QuestionnaireItem
        The protocol's items (``key``, ``inverted``: a "demand" item where
        higher is worse).
    scale : (int, int)
    condition : str
    step : int
        Spacing of the ratings on ``scale``.
    outcome : mapping
        ``duration_s``, ``reason``, ``collisions``, ``faults`` of the trial.
    participant : SimulatedParticipant
        Its bias and random stream.
    reference_s : float
        Trial duration that leaves the ratings at the prior, s.

    Returns
    -------
    dict of str to int
        Item key -> rating on the scale.
    """
    m = participant.model
    rng = participant.rng
    slow = float(np.clip((float(outcome.get("duration_s", reference_s)) - reference_s) / reference_s, -1.0, 2.0))
    trouble = float(outcome.get("collisions", 0)) + float(outcome.get("faults", 0)) + 3.0 * (
        outcome.get("reason") != "returned"
    )
    out: dict[str, int] = {}
    for item in items:
        prior = _prior(item, condition)
        worse = 1.0 if item.inverted else -1.0  # + is worse for demand items
        shift = 0.0
        if item.key == "temporal":
            shift += 1.5 * slow * worse
        if item.key in ("frustration", "performance"):
            shift += 0.7 * min(trouble, 4.0) * worse + 0.8 * slow * worse
        value = prior + shift - participant.rating_bias * worse + rng.normal(0.0, m.rating_noise_sd)
        out[item.key] = _on_scale(float(np.clip(value, 1.0, 10.0)), scale, step)
    return out


def answer_pairs(
    pairs: Sequence[tuple[str, str]], items: Sequence[Any], condition: str, participant: Rater
) -> list[PairChoice]:
    """Synthetic NASA-TLX comparisons: per pair the subscale with more expected workload, with noise.

    Parameters
    ----------
    pairs : sequence of (str, str)
        The pairs as shown (``study.tlx_pairs.pair_sequence``).
    items : sequence of QuestionnaireItem
        The TLX subscales (``key``, ``inverted``).

    Returns
    -------
    list of PairChoice
        One choice per pair, in the order given.
    """
    from study.tlx_pairs import PairChoice

    by_key = {item.key: item for item in items}
    load = {k: (_prior(it, condition) if it.inverted else 11.0 - _prior(it, condition)) for k, it in by_key.items()}
    rng = participant.rng
    out = []
    for position, (a, b) in enumerate(pairs, start=1):
        pick_a = load[a] + rng.normal(0.0, 1.0) >= load[b] + rng.normal(0.0, 1.0)
        out.append(PairChoice(position, a, b, a if pick_a else b))
    return out


