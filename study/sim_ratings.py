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
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from study.participant_sim import SimulatedParticipant

__all__ = ["QUESTIONNAIRE_PRIORS", "answer_questionnaire"]


#: item -> condition -> prior mean on the raw 1..10 scale (see the module docstring).
QUESTIONNAIRE_PRIORS: dict[str, dict[str, float]] = {
    "mental": {"voice": 5.5, "joystick": 4.5, "tactile": 3.5},
    "physical": {"voice": 4.0, "joystick": 6.0, "tactile": 3.0},
    "temporal": {"voice": 5.0, "joystick": 3.5, "tactile": 4.0},
    "performance": {"voice": 6.0, "joystick": 6.0, "tactile": 7.5},
    "frustration": {"voice": 5.5, "joystick": 5.5, "tactile": 3.0},
    "intuitiveness": {"voice": 6.0, "joystick": 6.0, "tactile": 8.0},
}


def answer_questionnaire(
    items: Sequence[Any],
    scale: tuple[int, int],
    condition: str,
    outcome: Mapping[str, Any],
    participant: SimulatedParticipant,
    *,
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
    lo, hi = scale
    m = participant.model
    rng = participant.rng
    slow = float(np.clip((float(outcome.get("duration_s", reference_s)) - reference_s) / reference_s, -1.0, 2.0))
    trouble = float(outcome.get("collisions", 0)) + float(outcome.get("faults", 0)) + 3.0 * (
        outcome.get("reason") != "returned"
    )
    out: dict[str, int] = {}
    for item in items:
        prior = QUESTIONNAIRE_PRIORS.get(item.key, {}).get(condition, 0.5 * (lo + hi))
        worse = 1.0 if item.inverted else -1.0  # + is worse for demand items
        shift = 0.0
        if item.key == "temporal":
            shift += 1.5 * slow * worse
        if item.key in ("frustration", "performance"):
            shift += 0.7 * min(trouble, 4.0) * worse + 0.8 * slow * worse
        value = prior + shift - participant.rating_bias * worse + rng.normal(0.0, m.rating_noise_sd)
        out[item.key] = int(np.clip(round(value), lo, hi))
    return out


