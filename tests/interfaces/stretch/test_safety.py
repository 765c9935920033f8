"""The safety gate: hand-checked cases and properties over arbitrary call sequences."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from interfaces.clock import ManualClock
from interfaces.events import EventRecorder
from interfaces.stretch.safety import SafetyGate, SafetyLimits
from interfaces.types import Velocity

LIMITS = SafetyLimits(max_linear=0.15, max_angular=0.5, max_linear_accel=0.5, watchdog_s=0.3, publish_rate_hz=20.0)


def make_gate(limits: SafetyLimits = LIMITS) -> tuple[SafetyGate, ManualClock, list[Velocity], EventRecorder]:
    clock = ManualClock()
    wire: list[Velocity] = []
    events = EventRecorder()
    return SafetyGate(limits, wire.append, clock=clock, events=events), clock, wire, events


def ramp_to(gate: SafetyGate, clock: ManualClock, v: Velocity, seconds: float) -> Velocity:
    out = gate.command(v)
    for _ in range(round(seconds / 0.05)):
        clock.advance(0.05)
        out = gate.command(v)
    return out


def test_clamps_to_the_conditions_limits_and_reports_once() -> None:
    gate, clock, wire, events = make_gate()
    out = ramp_to(gate, clock, Velocity(1.0, -2.0), 1.0)
    assert out == Velocity(0.15, -0.5)
    assert events.of_kind("safety") == [{"reason": "clamped", "linear": 1.0, "angular": -2.0}]


def test_never_reverses() -> None:
    gate, clock, wire, _ = make_gate()
    assert ramp_to(gate, clock, Velocity(-0.1, 0.2), 0.5) == Velocity(0.0, 0.2)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_commands_stop_the_robot_and_are_reported(bad: float) -> None:
    gate, clock, wire, events = make_gate()
    ramp_to(gate, clock, Velocity(0.1, 0.1), 1.0)
    assert gate.command(Velocity(0.1, bad)) == Velocity.ZERO
    assert gate.command(Velocity(bad, 0.0)) == Velocity.ZERO
    assert [e["reason"] for e in events.of_kind("safety")] == ["nan"]


def test_speeding_up_is_rate_limited_but_stopping_is_immediate() -> None:
    gate, clock, wire, _ = make_gate()
    gate.command(Velocity(0.15, 0.0))  # first output: no time has passed
    clock.advance(0.05)
    assert gate.command(Velocity(0.15, 0.0)).linear == pytest.approx(0.5 * 0.05)
    clock.advance(0.05)
    assert gate.command(Velocity(0.15, 0.0)).linear == pytest.approx(0.05)
    # 0.15 m/s is reached after 0.3 s of ramp at 0.5 m/s^2.
    out = ramp_to(gate, clock, Velocity(0.15, 0.0), 0.3)
    assert out.linear == pytest.approx(0.15)
    assert gate.command(Velocity.ZERO) == Velocity.ZERO  # no time advanced: immediate


def test_a_long_pause_does_not_allow_a_jump() -> None:
    gate, clock, wire, _ = make_gate()
    gate.command(Velocity.ZERO)
    clock.advance(10.0)
    # The ramp step is bounded by one 20 Hz period, whatever the gap.
    assert gate.command(Velocity(0.15, 0.0)).linear == pytest.approx(0.5 * 0.05)


def test_watchdog_zeroes_a_silent_caller_and_reports_it() -> None:
    gate, clock, wire, events = make_gate()
    ramp_to(gate, clock, Velocity(0.1, 0.3), 1.0)
    clock.advance(0.25)
    assert gate.tick() == Velocity(0.1, 0.3)
    clock.advance(0.1)  # 0.35 s since the last command
    assert gate.tick() == Velocity.ZERO
    clock.advance(0.05)
    assert gate.tick() == Velocity.ZERO
    assert [e["reason"] for e in events.of_kind("safety")] == ["watchdog"]
    # A new command moves again (ramping from zero).
    assert gate.command(Velocity(0.1, 0.3)).angular == 0.3


def test_republishing_at_20_hz_includes_zeros() -> None:
    gate, clock, wire, _ = make_gate()
    for _ in range(10):
        clock.advance(0.05)
        gate.tick()
    assert wire == [Velocity.ZERO] * 10


def test_emergency_stop_latches_until_cleared() -> None:
    gate, clock, wire, events = make_gate()
    ramp_to(gate, clock, Velocity(0.1, 0.0), 1.0)
    assert gate.estop("operator") == Velocity.ZERO
    for _ in range(5):
        clock.advance(0.05)
        assert gate.command(Velocity(0.1, 0.2)) == Velocity.ZERO
    gate.clear_estop()
    assert gate.tick() == Velocity.ZERO  # nothing moves until a new command
    clock.advance(0.05)
    assert gate.command(Velocity(0.1, 0.2)) == Velocity(0.025, 0.2)
    assert [e["reason"] for e in events.of_kind("safety")] == ["estop", "estop_cleared"]


def test_close_publishes_zero_and_stays_closed() -> None:
    gate, clock, wire, _ = make_gate()
    ramp_to(gate, clock, Velocity(0.1, 0.2), 1.0)
    assert gate.close() == Velocity.ZERO
    assert wire[-1] == Velocity.ZERO
    clock.advance(0.05)
    assert gate.command(Velocity(0.1, 0.2)) == Velocity.ZERO


def test_a_clock_running_backwards_stops_the_robot() -> None:
    class Settable:
        t = 10.0

        def now(self) -> float:
            return self.t

    clock = Settable()
    gate = SafetyGate(LIMITS, clock=clock)
    gate.command(Velocity(0.1, 0.2))
    clock.t = 5.0
    assert gate.tick() == Velocity.ZERO


def test_new_limits_apply_at_once() -> None:
    gate, clock, wire, _ = make_gate()
    ramp_to(gate, clock, Velocity(0.15, 0.5), 1.0)
    gate.set_limits(SafetyLimits(max_linear=0.05, max_angular=0.1))
    assert gate.tick() == Velocity(0.05, 0.1)


@pytest.mark.parametrize("field", ["max_linear", "max_angular", "watchdog_s"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_limits_reject_bad_values(field: str, bad: float) -> None:
    kwargs = {"max_linear": 0.1, "max_angular": 0.5, field: bad}
    with pytest.raises(ValueError, match=f"{field}="):
        SafetyLimits(**kwargs)


def test_limits_from_the_protocol() -> None:
    protocol = {
        "study": {"control_rate_hz": 20.0},
        "safety": {"watchdog_s": 0.3, "max_linear_accel": 0.5},
        "conditions": {"joystick": {"max_linear": 0.1, "max_angular": 0.52}},
    }
    assert SafetyLimits.from_mapping(protocol, "joystick") == SafetyLimits(0.1, 0.52, 0.5, 0.3, 20.0)
    with pytest.raises(ValueError, match="'voice' is not in the protocol"):
        SafetyLimits.from_mapping(protocol, "voice")


# -- properties ---------------------------------------------------------------

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-2.0, max_value=2.0),
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324]),
)
actions = st.one_of(
    st.tuples(st.just("command"), numbers, numbers),
    st.tuples(st.just("tick")),
    st.tuples(
        st.just("advance"),
        st.one_of(st.sampled_from([0.05, 0.1, 0.29, 0.31, 0.4, 0.55]), st.floats(0.0, 0.2), st.floats(0.0, 1e6)),
    ),
    st.tuples(st.just("estop")),
    st.tuples(st.just("clear")),
    st.tuples(st.just("close")),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(actions, max_size=80))
def test_no_sequence_of_calls_gets_past_the_gate(script: list[tuple]) -> None:
    gate, clock, wire, _ = make_gate()
    lim = gate.limits
    period = 1.0 / lim.publish_rate_hz
    last_out, last_t = Velocity.ZERO, None
    last_command_t: float | None = None
    estopped = closed = False
    fresh_since_clear = True

    for action in script:
        kind = action[0]
        if kind == "advance":
            clock.advance(action[1])
            continue
        before = len(wire)
        if kind == "command":
            out = gate.command(Velocity(action[1], action[2]))
            last_command_t = clock.now()
            fresh_since_clear = True
        elif kind == "tick":
            out = gate.tick()
        elif kind == "estop":
            out = gate.estop()
            estopped = True
        elif kind == "clear":
            gate.clear_estop()
            if estopped:
                fresh_since_clear = False
            estopped = False
            continue
        else:
            out = gate.close()
            closed = True
        assert len(wire) == before + 1 and wire[-1] == out  # every output reaches the wire
        now = clock.now()
        # Within the limits, finite, never reverse.
        assert math.isfinite(out.linear) and math.isfinite(out.angular)
        assert 0.0 <= out.linear <= lim.max_linear
        assert abs(out.angular) <= lim.max_angular
        # Speeding up never faster than the acceleration limit.
        dt = 0.0 if last_t is None else min(max(now - last_t, 0.0), period)
        assert out.linear <= last_out.linear + lim.max_linear_accel * dt + 1e-12
        # Latched stops, close, watchdog and a cleared estop without a new command: zero.
        silent = last_command_t is None or now - last_command_t > lim.watchdog_s
        if estopped or closed or silent or not fresh_since_clear:
            assert out == Velocity.ZERO
        last_out, last_t = out, now
