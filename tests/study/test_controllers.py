"""The controller registry: every kind builds its trial parts, simulated and live; an unknown kind is an error."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from interfaces.events import EventRecorder
from interfaces.joystick import JoystickConfig
from interfaces.types import Pose2D
from study.calibration import CalibrationResult
from study.controllers import CONTROLLERS, controller_kind
from study.errors import ProtocolError
from study.live_env import LiveEnvironment
from study.participant_sim import SimulatedParticipant
from study.protocol import Protocol, load_protocol
from study.sim_env import SimEnvironment

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.toml"
#: kind -> (controller class name, the simulated participant's actor class name)
EXPECTED = {
    "tactile": ("TactileController", "TactileActor"),
    "joystick": ("JoystickController", "JoystickActor"),
    "voice": ("VoiceController", "VoiceActor"),
}


@functools.cache
def _protocol() -> Protocol:
    return load_protocol(PILOT)


@functools.cache
def _calibration() -> CalibrationResult:
    """A CK-SVM fitted to simulated participant 0's grips (the tactile builders need a model)."""
    from interfaces.tactile import grip_dataset, make_intent_classifier

    X, y = grip_dataset(0)  # noqa: N806
    model = make_intent_classifier("ck-svm", random_state=0).fit(X, y)
    return CalibrationResult(np.empty((0, 45, 11, 5), np.float32), y, np.empty(0), model, {"grip_threshold": None}, {})


def test_an_unknown_kind_names_itself_and_the_known_ones() -> None:
    with pytest.raises(ProtocolError, match=r"controller 'head_tracking' is unknown; expected one of "
                                            r"\['joystick', 'tactile', 'voice'\]"):
        controller_kind("head_tracking")


def test_an_environment_refuses_a_kind_it_has_no_entry_for(monkeypatch: pytest.MonkeyPatch) -> None:
    """An unregistered kind is an error naming it (it used to become a voice controller)."""
    env = SimEnvironment(_protocol(), SimulatedParticipant(0, seed=3))
    monkeypatch.delitem(CONTROLLERS, "joystick")
    with pytest.raises(ProtocolError, match=r"controller 'joystick' is unknown"):
        env.trial("joystick", env.trial_clock(), EventRecorder(), _calibration())


@pytest.mark.parametrize("kind", sorted(EXPECTED))
def test_each_kind_reads_its_condition_through_its_config_type(kind: str) -> None:
    config = _protocol().controller_config(kind)
    expected: object = CONTROLLERS[kind].config()
    assert type(config) is expected
    assert config.max_linear == _protocol().condition(kind)["max_linear"]


def test_every_registered_kind_is_tested() -> None:
    assert sorted(CONTROLLERS) == sorted(EXPECTED)


@pytest.mark.parametrize("kind", sorted(EXPECTED))
def test_each_kind_builds_a_simulated_trial_the_participant_acts_in(kind: str) -> None:
    env = SimEnvironment(_protocol(), SimulatedParticipant(0, seed=3))
    clock = env.trial_clock()
    parts = env.trial(kind, clock, EventRecorder(), _calibration())
    try:
        controller, actor = EXPECTED[kind]
        assert type(parts.controller).__name__ == controller and type(parts.actor).__name__ == actor
        feed: object = parts.feed
        assert (feed is parts.actor) == (kind == "tactile")  # the simulated grip is the frame feed
        assert parts.actor is not None
        assert parts.actor.act(0.0, Pose2D(6.2, 1.0, 3.14159), "start") == []
    finally:
        if parts.cleanup is not None:
            parts.cleanup()


@pytest.mark.parametrize("kind", ["tactile", "joystick"])
def test_each_kind_builds_a_live_trial_with_the_console(kind: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Live: the sim robot and (tactile) the simulated sensor held in neutral; the console is added to any kind.

    The live voice builder (microphone and enrolment) is driven in test_live_env.py with WAV fixtures.
    """
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = LiveEnvironment(_protocol(), robot="sim", sensor="sim")
    parts = env.trial(kind, env.trial_clock(), EventRecorder(), _calibration())
    try:
        assert type(parts.controller).__name__ == EXPECTED[kind][0]
        assert parts.console is not None and parts.actor is None
        assert (parts.feed is not None) == (kind == "tactile")
        if parts.feed is not None:
            assert isinstance(parts.feed.frames(0.0), list)
    finally:
        assert parts.cleanup is not None
        parts.cleanup()


@dataclasses.dataclass(frozen=True, slots=True)
class _HeadTrackingConfig(JoystickConfig):
    """A fourth controller's config: here the joystick's keys under another controller name."""

    controller: str = "head_tracking"

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any]) -> _HeadTrackingConfig:
        base = JoystickConfig.from_mapping({**table, "controller": "joystick"})
        return cls(**{**dataclasses.asdict(base), "controller": "head_tracking"})


def test_a_fourth_controller_is_one_registry_entry(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A kind the protocol, the simulated environment and the trial loop know from its entry alone.

    The new kind reuses the joystick's config and builders (a head tracker would bring its own): the
    protocol accepts a condition naming it, and a simulated trial drives it to the end of the route.
    """
    from interfaces.stretch.room import Room
    from study.bag import BagRecorder
    from study.controllers import ControllerKind
    from study.storage import EventLog, read_events
    from study.trial import TrialRecorder, TrialSetup, open_trajectory, run_trial

    joystick = CONTROLLERS["joystick"]
    monkeypatch.setitem(CONTROLLERS, "head_tracking",
                        ControllerKind(lambda: _HeadTrackingConfig, joystick.live, joystick.simulated))
    path = tmp_path / "p.toml"
    path.write_text(PILOT.read_text().replace('controller = "joystick"', 'controller = "head_tracking"', 1))
    protocol = load_protocol(path)
    assert protocol.condition("joystick")["controller"] == "head_tracking"
    env = SimEnvironment(protocol, SimulatedParticipant(0, seed=3))
    clock = env.trial_clock()
    room = Room.from_mapping(protocol.raw)
    rec = TrialRecorder(EventLog(tmp_path / "e.jsonl", clock), BagRecorder(tmp_path / "bag", room=room),
                        open_trajectory(tmp_path / "t.csv"))
    parts = env.trial("joystick", clock, rec, _calibration())
    setup = TrialSetup("S01", "joystick", parts.controller, parts.link, clock, room=room, auto_phases=True,
                       actor=parts.actor, timeout_s=protocol.task.timeout_s)
    try:
        with parts.link:
            out = run_trial(setup, rec)
    finally:
        assert parts.cleanup is not None
        parts.cleanup()
        rec.close()
    assert out.reason == "returned"
    phases = [e["name"] for e in read_events(tmp_path / "e.jsonl") if e["kind"] == "phase"]
    assert phases == ["start", "reached_table", "picked_bottle", "returned"]


def test_the_preflight_checks_the_devices_each_remaining_condition_names(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Devices come from the registry entries of the conditions still to run, not from their names."""
    from study.controllers import ControllerKind
    from study.preflight import devices_for

    pilot = load_protocol(PILOT)
    assert devices_for(pilot, ["tactile", "joystick", "voice"], calibrated=True) == {
        "sensor": True, "joystick": True, "microphone": True}
    assert devices_for(pilot, ["voice"], calibrated=True) == {"sensor": False, "joystick": False, "microphone": True}
    assert devices_for(pilot, ["voice"], calibrated=False)["sensor"]  # the calibration still reads the sensor
    assert devices_for(pilot, [], calibrated=True) == {"sensor": False, "joystick": False, "microphone": False}

    joystick = CONTROLLERS["joystick"]
    monkeypatch.setitem(CONTROLLERS, "head_tracking", ControllerKind(
        lambda: _HeadTrackingConfig, joystick.live, joystick.simulated, frozenset({"microphone"})))
    path = tmp_path / "p.toml"
    path.write_text(PILOT.read_text().replace('controller = "joystick"', 'controller = "head_tracking"', 1))
    protocol = load_protocol(path)
    # the condition called "joystick" now runs a kind that reads the microphone and no stick
    assert devices_for(protocol, ["joystick"], calibrated=True) == {
        "sensor": False, "joystick": False, "microphone": True}
