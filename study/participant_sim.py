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
    full forward to go, full left or right to turn, centred to stop.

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

Questionnaire (synthetic; see :func:`answer_questionnaire`)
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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from interfaces.types import INTENT_LABELS, Intent, Pose2D, TactileFrame

__all__ = [
    "QUESTIONNAIRE_PRIORS",
    "Navigator",
    "ParticipantModel",
    "SimulatedParticipant",
    "answer_questionnaire",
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
        if abs(bearing) > m.turn_start_rad or (self.turning and abs(bearing) > m.turn_end_rad):
            self.turning = True
            if abs(bearing) > m.turn_in_place_rad and abs(speed) > m.stopped_speed:
                return "stop", bearing, marks
            return ("turn_left" if bearing > 0 else "turn_right"), bearing, marks
        self.turning = False
        return "forward", bearing, marks


_ACTION_INTENT = {
    "forward": Intent.SPEED_UP,
    "turn_left": Intent.TURN_LEFT,
    "turn_right": Intent.TURN_RIGHT,
    "stop": Intent.STOP,
}


class _Delayed:
    """A value that changes ``reaction`` seconds after it is decided."""

    def __init__(self, value: Any) -> None:
        self.value = value
        self._pending: list[tuple[float, Any]] = []
        self._decided = value

    def decide(self, now: float, value: Any, reaction: float) -> None:
        if value != self._decided:
            self._decided = value
            self._pending.append((now + reaction, value))

    def at(self, now: float) -> Any:
        while self._pending and self._pending[0][0] <= now:
            self.value = self._pending.pop(0)[1]
        return self.value


class _Base:
    def __init__(self, participant: SimulatedParticipant, protocol: Any) -> None:
        self.p = participant
        self.nav = Navigator(protocol, participant.model)
        self._next_decision = -math.inf
        self._last_pose: Pose2D | None = None
        self._last_t: float | None = None
        self.speed = 0.0
        self.yaw_rate = 0.0

    def _observe(self, now: float, pose: Pose2D | None) -> bool:
        if pose is not None and self._last_pose is not None and self._last_t is not None and now > self._last_t:
            moved = math.hypot(pose.x - self._last_pose.x, pose.y - self._last_pose.y)
            self.speed = moved / (now - self._last_t)
            self.yaw_rate = _wrap(pose.yaw - self._last_pose.yaw) / (now - self._last_t)
        if pose is not None:
            self._last_pose, self._last_t = pose, now
        if pose is None or now < self._next_decision:
            return False
        self._next_decision = now + self.p.model.decision_period_s
        return True


class TactileActor(_Base):
    """Holds intents on its simulated grip; is also the trial's :class:`~study.trial.FrameFeed`."""

    def __init__(self, participant: SimulatedParticipant, protocol: Any, t0: float) -> None:
        super().__init__(participant, protocol)
        self.intent = _Delayed(Intent.NEUTRAL)
        grip = participant.grip
        self._rng = participant.rng
        self._hold = grip.draw_hold(self._rng)  # this trial's hand placement
        self._tracked: Intent = Intent.NEUTRAL
        self._tracked_since = t0
        self._speed_at_onset = 0.0
        self.regrips = 0
        self._maps: dict[Intent, NDArray[np.float64]] = {}
        self._period = 1.0 / participant.model.tactile_rate_hz
        self._next_frame = t0
        self._seq = 0
        self._held = Intent.NEUTRAL
        self._prev_map = self._map(Intent.NEUTRAL)
        self._onset = -math.inf
        self.unplugged: tuple[float, float] | None = None  # (from, to) s: a simulated unplug
        self._now = t0

    def _map(self, intent: Intent) -> NDArray[np.float64]:
        if intent not in self._maps:
            self._maps[intent] = self.p.grip.pressure_map(intent, self._hold)
        return self._maps[intent]

    def act(self, now: float, pose: Pose2D | None, phase: str) -> list[str]:
        marks: list[str] = []
        if self._observe(now, pose) and pose is not None:
            action, _, marks = self.nav.decide(now, pose, self.speed)
            wanted = _ACTION_INTENT[action]
            if action == "forward" and self.speed >= self.p.max_linear - 0.005:
                wanted = Intent.NEUTRAL  # at full speed: just hold on
            self.intent.decide(now, wanted, self.p.reaction())
            self._adapt(now)
        return marks

    def _responding(self, intent: Intent) -> bool:
        m = self.p.model
        if intent is Intent.TURN_LEFT:
            return self.yaw_rate > 0.03
        if intent is Intent.TURN_RIGHT:
            return self.yaw_rate < -0.03
        if intent is Intent.SPEED_UP:
            return self.speed > self._speed_at_onset + 0.005 or self.speed >= self.p.max_linear - 0.005
        if intent is Intent.STOP:
            return self.speed < m.stopped_speed and abs(self.yaw_rate) < 0.03
        return True

    def _adapt(self, now: float) -> None:
        """Adjust the grip when the robot does not do what is held (a person presses differently)."""
        held = self.intent.at(now)
        if held is not self._tracked:
            self._tracked, self._tracked_since, self._speed_at_onset = held, now, self.speed
            return
        if self._responding(held):
            self._tracked_since = now
        elif now - self._tracked_since > self.p.model.adapt_after_s:
            self._regrip(now)
            self._tracked_since = now
            self.regrips += 1

    def _regrip(self, t: float) -> None:
        rise = self.p.grip.params.rise_time_s
        u = min(max((t - self._onset) / rise, 0.0), 1.0)
        self._prev_map = self._prev_map + (3 * u * u - 2 * u**3) * (self._map(self._held) - self._prev_map)
        self._hold = self.p.grip.draw_hold(self._rng)
        self._maps.clear()
        self._onset = t

    # -- FrameFeed -----------------------------------------------------------
    def frames(self, now: float) -> list[TactileFrame]:
        from interfaces.errors import SensorDisconnectedError

        self._now = now
        if self.unplugged is not None and self.unplugged[0] <= now < self.unplugged[1]:
            raise SensorDisconnectedError("simulated unplug of the tactile sensor")
        out = []
        rise = self.p.grip.params.rise_time_s
        while self._next_frame <= now + 1e-9:
            t = self._next_frame
            intent = self.intent.at(t)
            if intent is not self._held:
                u = min(max((t - self._onset) / rise, 0.0), 1.0)
                self._prev_map = self._prev_map + (3 * u * u - 2 * u**3) * (self._map(self._held) - self._prev_map)
                self._held, self._onset = intent, t
            u = min(max((t - self._onset) / rise, 0.0), 1.0)
            pressure = self._prev_map + (3 * u * u - 2 * u**3) * (self._map(self._held) - self._prev_map)
            out.append(TactileFrame(t, self.p.grip.sense(pressure, self._rng), self._seq))
            self._seq += 1
            self._next_frame += self._period
        return out

    def reconnect(self, now: float) -> bool:
        """The simulated sensor comes back once its unplug window is over."""
        self._now = now
        if self.unplugged is None or now >= self.unplugged[1]:
            self._next_frame = max(self._next_frame, now)
            return True
        return False

    def close(self) -> None:
        pass


class StickLike(Protocol):
    def set_axis(self, axis: int, value: float) -> None: ...


class JoystickActor(_Base):
    """Moves the virtual stick: full forward to go, full left / right to turn."""

    def __init__(self, participant: SimulatedParticipant, protocol: Any, stick: StickLike) -> None:
        super().__init__(participant, protocol)
        cond = protocol.condition("joystick")
        self.stick = stick
        self.axis_linear = int(cond.get("axis_linear", 1))
        self.axis_angular = int(cond.get("axis_angular", 0))
        self.forward = -1.0 if cond.get("invert_linear", True) else 1.0
        self.left = -1.0 if cond.get("invert_angular", True) else 1.0
        self.axes = _Delayed((0.0, 0.0))
        self._applied: tuple[float, float] | None = None

    def act(self, now: float, pose: Pose2D | None, phase: str) -> list[str]:
        marks: list[str] = []
        if self._observe(now, pose) and pose is not None:
            action, bearing, marks = self.nav.decide(now, pose, self.speed)
            lin = self.forward if action == "forward" or (
                action.startswith("turn") and abs(bearing) < self.p.model.turn_in_place_rad
            ) else 0.0
            ang = {"turn_left": self.left, "turn_right": -self.left}.get(action, 0.0)
            self.axes.decide(now, (lin, ang), self.p.reaction())
        axes = self.axes.at(now)
        if axes != self._applied:
            self._applied = axes
            self.stick.set_axis(self.axis_linear, axes[0])
            self.stick.set_axis(self.axis_angular, axes[1])
        return marks


_UTTER = {"turn_left": "turn left", "turn_right": "turn right", "speed_up": "speed up", "stop": "stop"}


class VoiceActor(_Base):
    """Speaks commands as text into the voice controller's handler, with simulated errors."""

    def __init__(self, participant: SimulatedParticipant, protocol: Any, say: Any, max_linear: float) -> None:
        super().__init__(participant, protocol)
        self.say = say
        self.max_linear = max_linear
        self._next_utterance = -math.inf
        self._queue: list[tuple[float, str]] = []
        self._last_turn_t = -math.inf
        self.utterances = 0

    def act(self, now: float, pose: Pose2D | None, phase: str) -> list[str]:
        m = self.p.model
        while self._queue and self._queue[0][0] <= now:
            _, text = self._queue.pop(0)
            self.say(self._recognised(text))
        marks: list[str] = []
        if not self._observe(now, pose) or pose is None or now < self._next_utterance or self._queue:
            return marks
        action, bearing, marks = self.nav.decide(now, pose, self.speed)
        turning_now = now < self._last_turn_t
        command: str | None = None
        arrived = action == "stop" and bearing == 0.0  # at the table / back at the start
        if arrived:
            if self.speed > m.stopped_speed:
                command = "stop"
        elif turning_now:
            pass  # wait for the in-place turn to finish
        elif abs(bearing) > m.voice_turn_start_rad:  # each command turns a fixed angle
            command = "turn_left" if bearing > 0 else "turn_right"
        elif self.speed < self.max_linear - 0.02:
            command = "speed_up"
        if command is not None:
            reaction = self.p.reaction()
            self._queue.append((now + reaction + m.utterance_s, _UTTER[command]))
            self._next_utterance = now + reaction + 2 * m.utterance_s
            if command.startswith("turn"):
                self._last_turn_t = now + reaction + m.utterance_s + 1.0
            self.utterances += 1
        return marks

    def _recognised(self, text: str) -> str:
        m, rng = self.p.model, self.p.rng
        u = float(rng.random())
        if u < m.voice_reject_p:
            return "um, " + text + " please"  # out of grammar: the handler rejects it
        if u < m.voice_reject_p + m.voice_confuse_p:
            others = [t for t in _UTTER.values() if t != text]
            return others[int(rng.integers(len(others)))]
        return text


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
    def tactile(self, protocol: Any, t0: float) -> TactileActor:
        self.max_linear = float(protocol.condition("tactile")["max_linear"])
        return TactileActor(self, protocol, t0)

    def joystick(self, protocol: Any, stick: StickLike) -> JoystickActor:
        return JoystickActor(self, protocol, stick)

    def voice(self, protocol: Any, say: Any) -> VoiceActor:
        return VoiceActor(self, protocol, say, float(protocol.condition("voice")["max_linear"]))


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
