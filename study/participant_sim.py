"""The simulated participant: walks the room with each controller, answers the questionnaire.

Every number of the behaviour model is in :class:`ParticipantModel` (frozen;
the demo records it in ``sub-<ID>/sim-participant.json``). The data it makes
is marked ``simulated: true``.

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
    It moves a virtual stick (:class:`VirtualStick`: SDL's own virtual
    joystick through pygame when available, see :func:`open_virtual_stick`):
    full forward to go, sideways in proportion to the bearing error (full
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
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from interfaces.types import INTENT_LABELS, Intent, Pose2D

__all__ = [
    "Navigator",
    "ParticipantModel",
    "SimulatedParticipant",
]


@dataclass(frozen=True, slots=True)
class ParticipantModel:
    """Parameters of the simulated participant (units in the names)."""

    reaction_median_s: float = 0.45
    reaction_log_sd: float = 0.25
    decision_period_s: float = 0.2
    turn_start_rad: float = 0.20
    turn_end_rad: float = 0.06
    turn_in_place_rad: float = 0.70
    stopped_speed: float = 0.01  # m/s: "the robot has stopped"
    arrive_fraction: float = 0.6  # stop when within this fraction of the target radius
    tactile_rate_hz: float = 50.0
    voice_turn_start_rad: float = math.radians(8.5)  # just over half of a 15 deg voice turn
    utterance_s: float = 1.2
    voice_reject_p: float = 0.08
    voice_confuse_p: float = 0.02
    calibration_reaction_s: float = 0.15
    adapt_after_s: float = 2.0
    steer_full_rad: float = 0.5  # joystick: full sideways deflection from this bearing error
    wall_contact_m: float = 0.03  # "touching": footprint this close to a wall or obstacle
    wall_clear_m: float = 0.08  # recovered: at least this clear ...
    wall_ahead_m: float = 0.15  # ... with a step this long straight ahead still clear
    wall_probe_rad: float = 0.15  # the turn tried each way to see which side gains clearance
    rating_noise_sd: float = 0.8
    rating_bias_sd: float = 0.6


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class Navigator:
    """Where to go next and what to do about it (shared by every condition).

    Parameters
    ----------
    protocol : study.protocol.Protocol
    model : ParticipantModel
    """

    def __init__(self, protocol: Any, model: ParticipantModel) -> None:
        from interfaces.stretch.room import Room

        self.room = Room.from_mapping(protocol.raw)
        self.recovering = 0  # +1 / -1: turning in place left / right, away from a wall; 0: not
        room = protocol.section("room")
        task = protocol.task
        self.model = model
        table = (float(room["table_stop"][0]), float(room["table_stop"][1]))
        start = (float(room["start"][0]), float(room["start"][1]))
        self.table_radius = float(room["table_radius"])
        self.start_radius = float(room["start_radius"])
        self.waypoint_radius = task.waypoint_radius
        self.pickup_s = task.pickup_s
        self._out = [*task.route_out, table]
        self._back = [*task.route_back, start]
        self.leg = "out"  # out -> pickup -> back -> done
        self._targets = list(self._out)
        self._pickup_since: float | None = None
        self.turning = False

    @property
    def target(self) -> tuple[float, float] | None:
        return self._targets[0] if self._targets else None

    def _final_radius(self) -> float:
        return self.model.arrive_fraction * (self.table_radius if self.leg == "out" else self.start_radius)

    def decide(self, now: float, pose: Pose2D, speed: float) -> tuple[str, float, list[str]]:
        """(action, bearing error in rad, phases marked) for the robot at ``pose``.

        ``action`` is "forward", "turn_left", "turn_right" or "stop".
        """
        marks: list[str] = []
        if self.leg == "pickup":
            if self._pickup_since is None and abs(speed) < self.model.stopped_speed:
                self._pickup_since = now
            if self._pickup_since is not None and now - self._pickup_since >= self.pickup_s:
                marks.append("picked_bottle")
                self.leg = "back"
                self._targets = list(self._back)
            else:
                return "stop", 0.0, marks
        if self.leg == "done" or self.target is None:
            return "stop", 0.0, marks
        while True:
            tx, ty = self.target  # type: ignore[misc]
            dist = math.hypot(tx - pose.x, ty - pose.y)
            last = len(self._targets) == 1
            if last and dist < self._final_radius():
                self.turning = False
                if self.leg == "out":
                    self.leg = "pickup"
                else:
                    self.leg = "done"
                return "stop", 0.0, marks
            if not last and dist < self.waypoint_radius:
                self._targets.pop(0)
                continue
            break
        bearing = _wrap(math.atan2(ty - pose.y, tx - pose.x) - pose.yaw)
        m = self.model
        recovery = self._wall_recovery(pose, speed)
        if recovery is not None:
            return recovery, (math.pi if recovery == "turn_left" else -math.pi), marks
        if abs(bearing) > m.turn_start_rad or (self.turning and abs(bearing) > m.turn_end_rad):
            self.turning = True
            if abs(bearing) > m.turn_in_place_rad and abs(speed) > m.stopped_speed:
                return "stop", bearing, marks
            return ("turn_left" if bearing > 0 else "turn_right"), bearing, marks
        self.turning = False
        return "forward", bearing, marks

    def _wall_recovery(self, pose: Pose2D, speed: float) -> str | None:
        """The action while getting away from a wall the robot touches, or None (navigate as usual)."""
        m = self.model
        clearance = self.room.clearance(pose)
        if not self.recovering:
            if clearance >= m.wall_contact_m:
                return None
            left = self.room.clearance((pose.x, pose.y, pose.yaw + m.wall_probe_rad))
            right = self.room.clearance((pose.x, pose.y, pose.yaw - m.wall_probe_rad))
            self.recovering = 1 if left >= right else -1
            self.turning = False
        ahead = self.room.clearance(
            (pose.x + m.wall_ahead_m * math.cos(pose.yaw), pose.y + m.wall_ahead_m * math.sin(pose.yaw), pose.yaw)
        )
        if clearance >= m.wall_clear_m and ahead >= m.wall_contact_m:
            self.recovering = 0
            return None
        if abs(speed) > m.stopped_speed:
            return "stop"
        return "turn_left" if self.recovering > 0 else "turn_right"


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
        self.max_linear = 0.15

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

    # -- conditions ------------------------------------------------------------
    def tactile(self, protocol: Any, t0: float) -> Any:
        self.max_linear = float(protocol.condition("tactile")["max_linear"])
        from study.sim_actors import TactileActor

        return TactileActor(self, protocol, t0)

    def joystick(self, protocol: Any, stick: Any) -> Any:
        from study.sim_actors import JoystickActor

        return JoystickActor(self, protocol, stick)

    def voice(self, protocol: Any, say: Any) -> Any:
        from study.sim_actors import VoiceActor

        return VoiceActor(self, protocol, say, float(protocol.condition("voice")["max_linear"]))


def model_record(participant: SimulatedParticipant) -> dict[str, Any]:
    """What a simulated participant's data says about how it was made (JSON)."""
    from study.sim_ratings import QUESTIONNAIRE_PRIORS

    return {
        "simulated": True,
        "participant_model": dataclasses.asdict(participant.model),
        "grip_row": participant.grip.grip_row,
        "rating_bias": participant.rating_bias,
        "questionnaire_priors": QUESTIONNAIRE_PRIORS,
        "intents": [i.value for i in INTENT_LABELS],
    }
