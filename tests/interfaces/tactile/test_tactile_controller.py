"""Tactile controller: the paper's control law, grip release, silence, faults, config, limits."""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from interfaces.clock import ManualClock
from interfaces.compat import tomllib
from interfaces.errors import SensorDisconnectedError
from interfaces.events import EventRecorder
from interfaces.tactile.controller import (
    LiveTactileController,
    TactileConfig,
    TactileController,
    grip_threshold_from_calibration,
)
from interfaces.tactile.serial_sensor import Tare
from interfaces.tactile.wire import BinaryDecoder, encode_binary
from interfaces.types import Controller, Intent, TactileFrame, Velocity

PILOT = Path(__file__).resolve().parents[3] / "protocols" / "pilot.toml"
L, R, S, X, N = Intent.TURN_LEFT, Intent.TURN_RIGHT, Intent.SPEED_UP, Intent.STOP, Intent.NEUTRAL


class CodeClassifier:
    """Predicts the label written in taxel (0, 0) of the window's newest frame (a test stand-in).

    The code is ``label / 10 + 0.05``, so a released hand (code of neutral, other taxels 0) has
    a total pressure below the default threshold.
    """

    def predict(self, X: np.ndarray) -> np.ndarray:
        return np.array([int(abs(X[0, -1, 0, 0]) * 10) % 5])


def taxels(intent: Intent | None, grip: float = 1.0) -> np.ndarray:
    """A frame: taxel (0, 0) codes the intent, the others hold ``grip`` (total = 54 * grip)."""
    out = np.full((11, 5), 0.0 if intent is None else grip)
    out[0, 0] = (N if intent is None else intent).label / 10 + 0.05
    return out


class Rig:
    """A controller on a manual clock, frames at 50 Hz, polls at 20 Hz."""

    def __init__(self, config: TactileConfig | None = None, **kwargs: object) -> None:
        self.events = EventRecorder()
        self.ctl = TactileController(config or TactileConfig(), CodeClassifier(), events=self.events, **kwargs)
        self.clock = ManualClock()
        self.seq = 0
        self.ctl.start()

    def hold(self, intent: Intent | None, seconds: float, grip: float = 1.0) -> list[Velocity]:
        """Frames of ``intent`` for ``seconds``; returns the velocities polled meanwhile (20 Hz)."""
        out = []
        for k in range(round(seconds * 50)):
            t = self.clock.advance(0.02)
            self.ctl.feed(TactileFrame(t, taxels(intent, grip), self.seq))
            self.seq += 1
            if k % 2 == 1:  # polls every 40 ms (about the trial loop's 20 Hz)
                out.append(self.ctl.poll(t))
        return out

    def silence(self, seconds: float) -> list[Velocity]:
        out = []
        for _ in range(round(seconds * 20)):
            out.append(self.ctl.poll(self.clock.advance(0.05)))
        return out


def test_is_a_controller() -> None:
    assert isinstance(Rig().ctl, Controller)


def test_turns_while_emitted_then_neutral_keeps_speed() -> None:
    rig = Rig()
    rig.hold(N, 1.5)
    v = rig.hold(S, 1.2)  # steps from 1.6 s; the 7th agreeing at ~2.2 s -> five increments by 2.7 s
    assert v[-1].linear == pytest.approx(0.05, abs=0.011) and v[-1].angular == 0.0
    speed = v[-1].linear
    v = rig.hold(L, 1.2)
    assert v[-1] == Velocity(speed, 0.15)  # turning keeps the forward speed; positive = left
    v = rig.hold(R, 1.2)
    assert v[-1] == Velocity(speed, -0.15)
    assert all(abs(x.angular) <= 0.15 for x in v)
    v = rig.hold(N, 0.5)
    assert v[-1] == Velocity(speed, 0.0)  # neutral stops turning (a disagreeing buffer is neutral)


def test_speed_up_adds_a_step_per_emission_and_is_capped() -> None:
    rig = Rig()
    rig.hold(N, 1.5)
    v = rig.hold(S, 4.0)
    linear = [x.linear for x in v]
    assert max(linear) == pytest.approx(0.15)
    assert all(x <= 0.15 + 1e-12 for x in linear)
    increments = np.diff(linear)
    assert np.all(increments >= -1e-12) and np.max(increments) <= 0.02 + 1e-9  # 0.01 per step, 2 steps per poll
    emitted = [e["intent"] for e in rig.events.of_kind("intent")]
    assert emitted.count("speed_up") >= 15


def test_stop_halts_at_once() -> None:
    rig = Rig()
    rig.hold(N, 1.5)
    rig.hold(S, 2.0)
    rig.hold(L, 1.0)
    before = rig.ctl.poll(rig.clock.now())
    assert before.linear > 0 and before.angular > 0
    events_before = len(rig.events.of_kind("intent"))
    v = rig.hold(X, 1.5)
    first_stop = [e["intent"] for e in rig.events.of_kind("intent")[events_before:]].index("stop")
    assert first_stop <= 10  # the unanimous buffer: seven agreeing steps after the window turns over
    assert v[-1] == Velocity.ZERO
    rig.hold(N, 1.0)
    assert rig.ctl.poll(rig.clock.now()) == Velocity.ZERO  # no reverse, and nothing restarts by itself


def test_grip_release_stops_after_300_ms_and_is_logged_once() -> None:
    rig = Rig()
    rig.hold(N, 1.5)
    rig.hold(S, 2.0)
    assert rig.ctl.poll(rig.clock.now()).linear > 0
    released_at = rig.clock.now()
    v = rig.hold(None, 0.28)  # hand off, frames keep coming
    assert all(x.linear > 0 for x in v)  # not yet 300 ms
    v = rig.hold(None, 0.3)
    assert v[-1] == Velocity.ZERO
    safety = rig.events.of_kind("safety")
    assert [e["reason"] for e in safety] == ["grip_released"]
    assert "below 2" in safety[0]["detail"]
    assert rig.ctl.halted_reason == "grip_released"
    assert rig.clock.now() - released_at < 0.7
    rig.hold(S, 3.0)  # re-grip: starts again from zero
    assert 0 < rig.ctl.poll(rig.clock.now()).linear < 0.15


def test_grip_threshold_from_the_calibration_wins() -> None:
    rig = Rig(grip_threshold=60.0)  # total pressure of a held frame is 54 + code
    rig.hold(N, 1.5)
    rig.hold(S, 2.0)
    assert rig.ctl.poll(rig.clock.now()) == Velocity.ZERO
    assert rig.events.of_kind("safety")[0]["reason"] == "grip_released"


def test_sensor_silence_stops_within_its_limit() -> None:
    rig = Rig()
    rig.hold(N, 1.5)
    rig.hold(S, 2.0)
    last = rig.clock.now()
    assert rig.ctl.poll(last + 0.19).linear > 0
    assert rig.ctl.poll(last + 0.21) == Velocity.ZERO
    assert rig.events.of_kind("safety")[-1]["reason"] == "sensor_silent"
    rig.clock.advance(0.21)
    rig.hold(S, 0.5)  # frames again: but the window must refill
    assert rig.ctl.poll(rig.clock.now()) == Velocity.ZERO
    assert rig.ctl.halted_reason is None


def test_fault_stops_and_is_logged() -> None:
    rig = Rig()
    rig.hold(N, 1.5)
    rig.hold(S, 2.0)
    rig.ctl.fault("sensor_disconnected", "port gone")
    assert rig.ctl.poll(rig.clock.now()) == Velocity.ZERO
    assert rig.events.of_kind("fault") == [{"reason": "sensor_disconnected", "detail": "port gone"}]
    assert rig.ctl.halted_reason == "sensor_disconnected"


def test_bad_frames_are_dropped_and_counted() -> None:
    rig = Rig()
    rig.hold(N, 1.5)
    bad = taxels(S)
    bad[4, 4] = math.nan
    rig.ctl.feed(TactileFrame(rig.clock.advance(0.02), bad, 0))
    rig.ctl.feed(TactileFrame(rig.clock.now() - 1.0, taxels(S), 1))  # time going back
    rig.ctl.feed(TactileFrame(rig.clock.advance(0.02), np.zeros((5, 11)), 2))
    assert rig.ctl.bad_frames == 3
    assert rig.ctl.poll(rig.clock.now()) == Velocity.ZERO


def test_intent_events_and_console_state() -> None:
    rig = Rig()
    rig.hold(N, 1.5)
    rig.hold(L, 0.3)
    last = rig.events.of_kind("intent")[-1]
    assert last == {"intent": "neutral", "raw": "turn_left"}
    assert rig.ctl.last_raw is L and rig.ctl.last_intent is N
    assert rig.ctl.buffer[-1] is L and len(rig.ctl.buffer) == 7
    assert rig.ctl.last_frame is not None


def test_before_start_and_after_stop_zero() -> None:
    ctl = TactileController(TactileConfig(), CodeClassifier())
    assert ctl.poll(0.0) == Velocity.ZERO
    assert ctl.feed(TactileFrame(0.0, taxels(S), 0)) is None
    rig = Rig()
    rig.hold(N, 1.5)
    rig.hold(S, 2.0)
    rig.ctl.stop()
    assert rig.ctl.poll(rig.clock.now()) == Velocity.ZERO


# -- config ------------------------------------------------------------------


def test_config_from_the_pilot_protocol() -> None:
    table = tomllib.loads(PILOT.read_text())["conditions"]["tactile"]
    config = TactileConfig.from_mapping(table)
    assert (config.turn_rate, config.speed_step, config.max_linear) == (0.15, 0.01, 0.15)
    assert config.buffer_length == 7 and config.window_samples == 45
    for name in ("unanimous", "asymmetric", "hysteresis"):
        assert config.make_filter(name).name == name


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"turn_rte": 0.1}, "unknown key 'turn_rte'"),
        ({"max_linear": -1}, r"max_linear = -1: expected a number > 0"),
        ({"speed_step": "fast"}, r"speed_step = 'fast'"),
        ({"buffer_length": 2.5}, r"buffer_length = 2.5: expected an integer"),
        ({"output_filter": "median"}, r"output_filter = 'median': expected one of"),
        ({"turn_rate": 0.3}, r"turn_rate = 0.3: expected at most max_angular"),
        ({"filter_params": {"asymmetric": {"votes": {"stop": 12}}}}, r"filter_params.asymmetric: .*votes.stop=12"),
        ({"controller": "joystick"}, r"controller = 'joystick'"),
        ({"sensor_silence_s": math.nan}, r"sensor_silence_s = nan"),
    ],
)
def test_config_names_bad_keys_and_values(change: dict, message: str) -> None:
    table = tomllib.loads(PILOT.read_text())["conditions"]["tactile"]
    with pytest.raises(ValueError, match=message):
        TactileConfig.from_mapping({**table, **change})


def test_grip_threshold_from_calibration() -> None:
    held = np.full((4, 45, 11, 5), 0.1)  # total 5.5
    released = np.full((10, 11, 5), 0.01)  # total 0.55
    assert grip_threshold_from_calibration(held, released) == pytest.approx(3.025)
    assert grip_threshold_from_calibration(held) == pytest.approx(0.4 * 5.5)
    with pytest.raises(ValueError, match="not below"):
        grip_threshold_from_calibration(held, np.full((3, 11, 5), 0.2))


# -- the live wrapper ------------------------------------------------------------


class ListSource:
    def __init__(self, frames: list[TactileFrame], done: threading.Event) -> None:
        self.frames, self.done = frames, done

    def __iter__(self) -> Iterator[TactileFrame]:
        yield from self.frames
        self.done.set()
        raise SensorDisconnectedError("unplugged after the list")

    def close(self) -> None:
        pass


def test_live_wrapper_feeds_the_core_and_reports_faults() -> None:
    events = EventRecorder()
    faulted = threading.Event()

    def sink(kind: str, /, **fields: object) -> None:
        events(kind, **fields)
        if kind == "fault":
            faulted.set()

    core = TactileController(TactileConfig(), CodeClassifier(), events=sink)
    frames = [TactileFrame(k * 0.02, taxels(N if k < 75 else S), k) for k in range(250)]
    done = threading.Event()
    live = LiveTactileController(core, lambda: ListSource(frames, done), reconnect_s=5.0)
    live.start()
    try:
        assert done.wait(timeout=5) and faulted.wait(timeout=5)
        v = live.poll(frames[-1].t)
        assert v == Velocity.ZERO  # the fault (after the list) halts
        intent, raw, buffer, last = live.snapshot()
        assert raw is S and last is not None and last.seq == 249
    finally:
        live.stop()
    assert events.of_kind("fault")[0]["reason"] == "sensor_disconnected"
    assert "speed_up" in [e["intent"] for e in events.of_kind("intent")]


# -- properties: no input makes the controller exceed its limits or reverse ------------------------

finite_or_not = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.sampled_from([0.0, 1.0, 2.0, 3.0, 4.0]),
)


@st.composite
def configs(draw: st.DrawFn) -> TactileConfig:
    max_linear = draw(st.floats(0.01, 1.0))
    max_angular = draw(st.floats(0.01, 2.0))
    return TactileConfig.from_mapping({
        "max_linear": max_linear,
        "max_angular": max_angular,
        "turn_rate": draw(st.floats(0.001, 1.0)) * max_angular,
        "speed_step": draw(st.floats(0.001, 1.0)) * max_linear,
        "output_filter": draw(st.sampled_from(["unanimous", "asymmetric", "hysteresis"])),
        "buffer_length": draw(st.integers(1, 9)),
        "grip_threshold": draw(st.floats(0.01, 100.0)),
    })


ops = st.lists(
    st.one_of(
        st.tuples(st.just("frame"), st.floats(-0.05, 0.3), st.integers(0, 4), finite_or_not, st.booleans()),
        st.tuples(st.just("poll"), st.floats(0.0, 0.5)),
        st.tuples(st.just("fault")),
    ),
    max_size=300,
)


def check(v: Velocity, config: TactileConfig) -> None:
    assert v.is_finite()
    assert 0.0 <= v.linear <= config.max_linear
    assert abs(v.angular) <= config.max_angular


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(config=configs(), sequence=ops)
def test_property_no_frames_exceed_limits_or_reverse(config: TactileConfig, sequence: list[tuple]) -> None:
    ctl = TactileController(config, CodeClassifier())
    ctl.start()
    t = 0.0
    for op in sequence:
        if op[0] == "frame":
            _, dt, code, grip, nan_one = op
            t += dt
            frame = np.full((11, 5), grip, dtype=float)
            frame[0, 0] = code / 10 + 0.05
            if nan_one:
                frame[5, 2] = math.nan
            ctl.feed(TactileFrame(t, frame, 0))
            check(ctl.poll(t), config)
        elif op[0] == "poll":
            t += op[1]
            check(ctl.poll(t), config)
        else:
            ctl.fault("sensor_disconnected", "hypothesis")
            check(ctl.poll(t), config)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    config=configs(),
    chunks=st.lists(
        st.one_of(
            st.binary(max_size=200),
            st.tuples(st.integers(0, 65535), st.integers(0, 4), st.integers(0, 4095)).map(
                lambda p: encode_binary(p[0], np.r_[10 * p[1] + 5, np.full(54, p[2])])
            ),
        ),
        max_size=120,
    ),
)
def test_property_garbage_bytes_through_the_wire(config: TactileConfig, chunks: list[bytes]) -> None:
    decoder = BinaryDecoder()
    tare = Tare(baseline=np.zeros((11, 5)), scale=np.full((11, 5), 1 / 100))
    ctl = TactileController(config, CodeClassifier())
    ctl.start()
    t = 0.0
    for chunk in chunks:
        t += 0.02
        for raw in decoder.feed(chunk):
            ctl.feed(TactileFrame(t, tare.apply(raw.values), raw.seq))
            t += 1e-4
        check(ctl.poll(t), config)
