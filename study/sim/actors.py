"""What the simulated participant does in each condition (see :mod:`study.participant_sim`).

Tactile: holds intents on its own grip model and is the trial's frame feed.
Joystick: moves an SDL virtual stick. Voice: says commands as text, with
simulated recognition errors. All share the route :class:`~study.sim.navigator.Navigator`
and a human reaction time. An actor uses its participant only through
:class:`ActingParticipant`, so this module never imports the participant.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from interfaces.types import Intent, Pose2D, TactileFrame
from study.sim.model import ParticipantModel, wrap_angle
from study.sim.navigator import Navigator

if TYPE_CHECKING:
    from interfaces.tactile.skin_grip import GripModel

__all__ = ["ActingParticipant", "JoystickActor", "StickLike", "TactileActor", "VoiceActor"]


class ActingParticipant(Protocol):
    """What an actor uses of its participant (:class:`study.participant_sim.SimulatedParticipant`)."""

    model: ParticipantModel
    rng: np.random.Generator
    grip: GripModel

    def reaction(self) -> float:
        """A human reaction time, s."""
        ...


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
    def __init__(self, participant: ActingParticipant, protocol: Any) -> None:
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
            self.yaw_rate = wrap_angle(pose.yaw - self._last_pose.yaw) / (now - self._last_t)
        if pose is not None:
            self._last_pose, self._last_t = pose, now
        if pose is None or now < self._next_decision:
            return False
        self._next_decision = now + self.p.model.decision_period_s
        return True


class TactileActor(_Base):
    """Holds intents on its simulated grip; is also the trial's :class:`~study.trial.FrameFeed`."""

    def __init__(self, participant: ActingParticipant, protocol: Any, t0: float, max_linear: float) -> None:
        super().__init__(participant, protocol)
        self.max_linear = max_linear  # the condition's top speed, m/s: at it, just hold on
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
            if action == "forward" and self.speed >= self.max_linear - 0.005:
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
            return self.speed > self._speed_at_onset + 0.005 or self.speed >= self.max_linear - 0.005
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
    """Moves the virtual stick: full forward to go, sideways in proportion to the bearing error."""

    def __init__(self, participant: ActingParticipant, protocol: Any, stick: StickLike,
                 cond: Mapping[str, Any]) -> None:
        super().__init__(participant, protocol)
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
            # steer in proportion to the bearing error (full deflection from steer_full_rad), in 0.1 steps
            steer = 0.0 if action == "stop" else float(np.clip(bearing / self.p.model.steer_full_rad, -1.0, 1.0))
            ang = round(self.left * steer, 1) if abs(steer) > 0.25 else 0.0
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

    def __init__(self, participant: ActingParticipant, protocol: Any, say: Any, max_linear: float) -> None:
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


