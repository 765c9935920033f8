"""The simulated participant: walks the room with each controller, answers the questionnaire.

Every number of the behaviour model is in :class:`~study.sim.model.ParticipantModel`
(frozen; the demo records it in ``sub-<ID>/sim-participant.json``). The data
it makes is marked ``simulated: true``. The route is
:class:`~study.sim.navigator.Navigator` and what it does in each condition
:mod:`study.sim.actors`; both are re-exported here, and neither imports this
module.

Navigation (all conditions)
    The participant follows the protocol's route: ``[task].route_out`` via
    points, the table stop, the pickup (``[task].pickup_s`` standing still),
    ``[task].route_back``, the start. Every ``decision_period_s`` it looks at
    the robot's room pose and picks an action from the bearing to the next
    point: turn when the bearing error exceeds ``turn_start_rad`` (until it is
    below ``turn_end_rad``), stop first and turn in place above
    ``turn_in_place_rad``, otherwise go forward; stop inside the target radius
    (a via point is passed within ``[task].waypoint_radius``). A decision takes
    effect after a human reaction time, log-normal with median
    ``reaction_median_s`` and log-sd ``reaction_log_sd``.
    The participant watches the robot: when it has not responded to what
    they hold (turning the right way, speeding up, stopping) for
    ``adapt_after_s``, they adjust the grip (tactile: a new hand placement).

Tactile
    Its own grip (:class:`interfaces.tactile.skin.GripModel`, drawn per
    participant) turns the held intent into frames at ``tactile_rate_hz``;
    the frames go through the real decoder, output filter and controller.

Joystick
    It moves an SDL virtual joystick
    (:class:`interfaces.sdl_virtual.VirtualJoystick`, read by the real
    joystick controller through pygame): full forward to go, sideways in proportion to the bearing error (full
    deflection from ``steer_full_rad``), centred to stop.

Voice
    It says a command (``turn left``, ``turn right``, ``speed up``, ``stop``)
    as text into the voice controller's command handler, one utterance per
    ``utterance_s`` at most, waiting for an in-place turn to finish before
    the next: a turn command when the bearing error exceeds
    ``voice_turn_start_rad`` (just over half a turn step, so it converges),
    "speed up" until at the condition's top speed, "stop" on arrival. Recognition errors are simulated: with probability
    ``voice_reject_p`` the utterance is not understood (nothing happens; the
    participant repeats it at the next decision) and with ``voice_confuse_p``
    it is heard as another command chosen uniformly.

Questionnaire (synthetic; see :func:`study.sim_ratings.answer_questionnaire`)
    Ratings come from a documented model, not from people: a per-condition
    prior for each item (chosen by us to reflect the paper's qualitative
    account, Section V-C: voice tedious for large turns, the joystick
    physically demanding with a bottle in hand, Tac-Nav the most natural),
    shifted by what happened in this simulated trial (longer duration ->
    higher temporal demand and lower performance; collisions, faults and
    timeouts -> higher frustration, lower performance), plus a participant
    bias and item noise, rounded and clipped to the scale. Differences
    between conditions in the demo's ratings are therefore put in by this
    model; they are not evidence about the interfaces.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from interfaces.types import INTENT_LABELS, Intent
from study.sim.model import ParticipantModel
from study.sim.navigator import Navigator
from study.sim_ratings import QUESTIONNAIRE_PRIORS

__all__ = [
    "Navigator",
    "ParticipantModel",
    "SimulatedParticipant",
]


class SimulatedParticipant:
    """One simulated participant: a grip, a reaction time, a rating bias.

    Parameters
    ----------
    index : int
        Enrolment index (0-based); with ``seed`` it fixes everything.
    seed : int
        Study seed.
    model : ParticipantModel, optional
    """

    def __init__(self, index: int, seed: int, model: ParticipantModel | None = None) -> None:
        from interfaces.tactile.skin import GripModel

        self.index = index
        self.model = model or ParticipantModel()
        self.rng = np.random.default_rng([seed, index, 0x5175])
        self.grip = GripModel.for_participant(np.random.default_rng([seed, index, 0x6772]))
        self.rating_bias = float(self.rng.normal(0.0, self.model.rating_bias_sd))

    def reaction(self) -> float:
        m = self.model
        return float(m.reaction_median_s * math.exp(self.rng.normal(0.0, m.reaction_log_sd)))

    # -- calibration ---------------------------------------------------------
    def calibration_schedule(self, slots: Sequence[Any]) -> list[tuple[float, Intent | None]]:
        """The intent schedule a participant follows for the calibration prompts.

        Neutral hold during countdowns; each prompted intent from the
        recording's start plus a short (anticipated) reaction; in each rest the
        hand lets go and takes the handle again (a new placement, so the
        windows vary the way re-grips do).
        """
        m = self.model
        out: list[tuple[float, Intent | None]] = [(0.0, Intent.NEUTRAL)]
        for slot in slots:
            lag = float(np.clip(self.rng.normal(m.calibration_reaction_s, 0.08), -0.05, 0.4))
            if slot.intent is not Intent.NEUTRAL:
                out.append((max(out[-1][0] + 1e-3, slot.start + lag), slot.intent))
            # relax in the rest: let go, then take the handle again (a new hand placement)
            out.append((slot.end + 0.05, None))
            out.append((slot.end + 0.35, Intent.NEUTRAL))
        return out

    def calibration_source(
        self, spec: Any, intents: Sequence[Intent] | None = None, *, t0: float = 0.0, realtime: bool = False
    ) -> Any:
        """A simulated sensor stream that follows the calibration prompts (``realtime``: paced at 50 Hz)."""
        from interfaces.tactile.sim_source import SimulatedTactileSource
        from study.calibration import prompt_timeline

        slots = prompt_timeline(spec, intents)
        duration = slots[-1].end + 0.5
        return SimulatedTactileSource(
            self.grip, self.calibration_schedule(slots), duration, self.rng, jitter_s=0.002, t0=t0,
            realtime=realtime,
        )

    def calibration_decision(self, cv_accuracy: float, confusion: NDArray[np.int64], labels: Sequence[str],
                             attempt: int) -> tuple[str, str | None]:
        """The simulated experimenter: redo the worst intent once if its recall is below 0.8."""
        recall = np.diag(confusion) / np.maximum(confusion.sum(axis=1), 1)
        worst = int(np.argmin(recall))
        if attempt == 1 and recall[worst] < 0.8:
            return "redo", labels[worst]
        return "accept", None


def model_record(participant: SimulatedParticipant) -> dict[str, Any]:
    """What a simulated participant's data says about how it was made (JSON)."""
    return {
        "simulated": True,
        "participant_model": dataclasses.asdict(participant.model),
        "grip_row": participant.grip.grip_row,
        "rating_bias": participant.rating_bias,
        "questionnaire_priors": QUESTIONNAIRE_PRIORS,
        "intents": [i.value for i in INTENT_LABELS],
    }
