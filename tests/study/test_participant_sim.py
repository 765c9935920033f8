from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from interfaces.types import Intent, Pose2D
from study.calibration import prompt_timeline
from study.participant_sim import Navigator, ParticipantModel, SimulatedParticipant
from study.protocol import load_protocol
from study.sim.actors import VoiceActor, _Delayed
from study.sim_ratings import QUESTIONNAIRE_PRIORS, answer_questionnaire

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"


@pytest.fixture(scope="module")
def protocol():  # noqa: ANN201
    return load_protocol(PILOT)


def test_navigator_turns_towards_the_passage_then_goes(protocol) -> None:  # noqa: ANN001
    nav = Navigator(protocol, ParticipantModel())
    # start (6.2, 1.0) facing -x; first via point (4.4, 2.25): bearing atan2(1.25, -1.8) - pi = -0.607 rad
    action, bearing, marks = nav.decide(0.0, Pose2D(6.2, 1.0, math.pi), 0.0)
    assert action == "turn_right" and bearing == pytest.approx(math.atan2(1.25, -1.8) - math.pi) and marks == []
    facing = math.atan2(1.25, -1.8)
    assert nav.decide(1.0, Pose2D(6.2, 1.0, facing), 0.0)[0] == "forward"
    # moving fast with the target behind: stop first, then turn in place
    assert nav.decide(2.0, Pose2D(6.2, 1.0, facing + math.pi), 0.1)[0] == "stop"
    assert nav.decide(3.0, Pose2D(6.2, 1.0, facing + math.pi), 0.0)[0].startswith("turn")


def test_navigator_picks_up_then_returns(protocol) -> None:  # noqa: ANN001
    nav = Navigator(protocol, ParticipantModel())
    table = Pose2D(1.45, 1.2, math.pi)
    nav._targets = [(1.4, 1.2)]  # on the last leg of the way out
    assert nav.decide(0.0, table, 0.0) == ("stop", 0.0, []) and nav.leg == "pickup"
    assert nav.decide(4.0, table, 0.0)[2] == []  # standing still from here
    assert nav.decide(11.9, table, 0.0)[2] == []
    action, _, marks = nav.decide(12.0, table, 0.0)  # pickup_s = 8 s of standing still
    assert marks == ["picked_bottle"] and nav.leg == "back" and nav.target == (2.6, 2.25)


def test_navigator_touching_a_wall_turns_in_place_away_from_it(protocol) -> None:  # noqa: ANN001
    nav = Navigator(protocol, ParticipantModel())
    nav._targets = [(1.4, 1.2)]  # the table, straight ahead behind the passage's lower wall (x 3.3..3.7)
    touching = Pose2D(3.7 + 0.17 + 0.01, 1.2, math.pi)  # footprint's front 1 cm from the wall, facing it
    assert nav.decide(0.0, Pose2D(5.0, 1.2, math.pi), 0.0)[0] == "forward"  # clear: straight at the table
    assert nav.decide(1.0, touching, 0.1)[0] == "stop"  # moving: stop first, never reverse
    turn = nav.decide(2.0, touching, 0.0)[0]
    assert turn in ("turn_left", "turn_right")
    half_way = Pose2D(touching.x, touching.y, math.pi + (0.6 if turn == "turn_left" else -0.6))
    assert nav.decide(3.0, half_way, 0.0)[0] == turn  # the wall still ahead: keep turning the same way
    along = Pose2D(touching.x + 0.1, touching.y, math.pi + (math.pi / 2 if turn == "turn_left" else -math.pi / 2))
    nav.decide(4.0, along, 0.0)
    assert nav.recovering == 0  # clear, the way ahead too: navigating as usual again


def test_decisions_take_effect_after_the_reaction_time() -> None:
    d = _Delayed(Intent.NEUTRAL)
    d.decide(1.0, Intent.TURN_LEFT, 0.4)
    assert d.at(1.3) is Intent.NEUTRAL and d.at(1.41) is Intent.TURN_LEFT


def test_calibration_schedule_follows_the_prompts(protocol) -> None:  # noqa: ANN001
    person = SimulatedParticipant(0, seed=1)
    slots = prompt_timeline(protocol.calibration)
    schedule = person.calibration_schedule(slots)
    assert schedule[0] == (0.0, Intent.NEUTRAL)
    first = slots[0]
    held = [i for t, i in schedule if first.start - 0.1 <= t <= first.start + 0.45]
    assert held == [Intent.TURN_LEFT]
    assert (first.end + 0.05, None) in schedule  # lets go in the rest


def test_voice_error_rates_are_as_documented(protocol) -> None:  # noqa: ANN001
    person = SimulatedParticipant(0, seed=2)
    actor = VoiceActor(person, protocol, say=lambda text: None, max_linear=0.14)
    heard = [actor._recognised("speed up") for _ in range(5000)]
    rejected = sum(h.startswith("um,") for h in heard) / len(heard)
    confused = sum(h not in ("speed up",) and not h.startswith("um,") for h in heard) / len(heard)
    m = person.model
    assert rejected == pytest.approx(m.voice_reject_p, abs=0.015)
    assert confused == pytest.approx(m.voice_confuse_p, abs=0.008)


def test_questionnaire_model(protocol) -> None:  # noqa: ANN001
    q = protocol.questionnaire
    person = SimulatedParticipant(3, seed=4)
    fine = {"duration_s": 150.0, "reason": "returned", "collisions": 0, "faults": 0}
    slow = {"duration_s": 290.0, "reason": "timeout", "collisions": 2, "faults": 0}
    a = [answer_questionnaire(q.items, q.scale, "tactile", fine, person) for _ in range(300)]
    b = [answer_questionnaire(q.items, q.scale, "tactile", slow, person) for _ in range(300)]
    for answers in (a, b):
        assert all(set(r) == {i.key for i in q.items} and all(1 <= v <= 10 for v in r.values()) for r in answers)
    mean = lambda rs, k: float(np.mean([r[k] for r in rs]))  # noqa: E731
    assert mean(b, "temporal") > mean(a, "temporal") + 1.0
    assert mean(b, "frustration") > mean(a, "frustration") + 1.0
    assert mean(b, "performance") < mean(a, "performance") - 1.0
    assert abs(mean(a, "intuitiveness") - (QUESTIONNAIRE_PRIORS["intuitiveness"]["tactile"] + person.rating_bias)) < 0.5
