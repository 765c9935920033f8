"""A simulated tactile sensor: a participant's grip model streamed like the real board.

:class:`SimulatedTactileSource` turns an intent schedule into frames from the
simulated skin (:class:`interfaces.tactile.skin.GripModel`) at the sensor's
rate (about 50 Hz, with an optional clock drift and per-frame jitter), either
as fast as they are consumed (time stamps on the simulated time line) or
paced in real time (stamps on the monotonic clock). :func:`encode_frames`
turns frames into wire bytes with the ADC offset and gain that
:func:`sim_tare` undoes, so a simulated participant can be streamed through a
pseudo-terminal or a socket into the real serial driver.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Iterable, Iterator, Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from interfaces.clock import Clock, MonotonicClock
from interfaces.tactile.serial_sensor import Tare
from interfaces.tactile.skin import GripModel
from interfaces.tactile.wire import encode_binary, encode_text
from interfaces.types import INTENT_LABELS, Intent, TactileFrame

__all__ = [
    "SIM_ADC_BASELINE",
    "SIM_ADC_GAIN",
    "SimulatedTactileSource",
    "encode_frames",
    "intent_at",
    "random_schedule",
    "sim_tare",
    "to_counts",
]

SIM_ADC_BASELINE = 200.0  # counts with no touch
SIM_ADC_GAIN = 1000.0  # counts per unit of skin pressure (1.0 = a firm press on one taxel)

Schedule = Sequence[tuple[float, Intent | None]]


def random_schedule(
    duration_s: float,
    seed: int | np.random.Generator | None = None,
    *,
    min_hold_s: float = 2.0,
    max_hold_s: float = 6.0,
    intents: Sequence[Intent] = INTENT_LABELS,
    lead_in: Intent | None = Intent.NEUTRAL,
    lead_in_s: float = 1.5,
) -> list[tuple[float, Intent | None]]:
    """Intent changes at random times: each hold is uniform in [min_hold_s, max_hold_s].

    Consecutive segments always differ. The stream starts with ``lead_in``
    (a neutral hold) for ``lead_in_s``, so the first change is not the grasp.

    Returns
    -------
    list of (start_s, intent)
        In time order, starting at 0.
    """
    if not 0 < min_hold_s <= max_hold_s:
        raise ValueError(f"hold range [{min_hold_s!r}, {max_hold_s!r}] s must be positive and ordered")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    out: list[tuple[float, Intent | None]] = [(0.0, lead_in)]
    t, current = lead_in_s, lead_in
    while t < duration_s:
        choices = [i for i in intents if i is not current]
        current = choices[int(rng.integers(len(choices)))]
        out.append((t, current))
        t += float(rng.uniform(min_hold_s, max_hold_s))
    return out


def intent_at(schedule: Schedule, t: float) -> Intent | None:
    """The scheduled intent at time ``t`` (s, relative to the schedule's start)."""
    current: Intent | None = None
    for start, intent in schedule:
        if start > t:
            break
        current = intent
    return current


class SimulatedTactileSource:
    """Frames of a simulated participant for an intent schedule (a TactileSource).

    Parameters
    ----------
    model : GripModel
        The participant's grip.
    schedule : sequence of (start_s, intent or None)
        Intent changes (None = hand off), starts relative to the stream start.
    duration_s : float
        Stream length, s.
    seed : int or Generator, optional
        Noise and re-grips.
    rate_hz : float
        Nominal sensor rate, Hz.
    drift : float
        Relative clock error of the board (0.02 = 2 % fast); the frames' time
        stamps run at ``rate_hz * (1 + drift)``.
    jitter_s : float
        Standard deviation of per-frame arrival jitter, s (kept monotonic).
    realtime : bool
        Pace frames in real time on ``clock`` (stamps are clock times) instead
        of yielding them as fast as they are consumed.
    t0 : float, optional
        Stamp of the first frame (faster than real time); default 0.
    clock : Clock, optional
        For ``realtime``; default the monotonic clock.
    """

    def __init__(
        self,
        model: GripModel,
        schedule: Schedule,
        duration_s: float,
        seed: int | np.random.Generator | None = None,
        *,
        rate_hz: float = 50.0,
        drift: float = 0.0,
        jitter_s: float = 0.0,
        realtime: bool = False,
        t0: float = 0.0,
        clock: Clock | None = None,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"sensor rate {rate_hz!r} Hz must be positive")
        if not (math.isfinite(drift) and -0.5 < drift < 0.5):
            raise ValueError(f"clock drift {drift!r} must be a small fraction in (-0.5, 0.5)")
        if not (math.isfinite(jitter_s) and 0 <= jitter_s < 0.5 / rate_hz):
            raise ValueError(f"jitter {jitter_s!r} s must be in [0, half a frame period)")
        self.schedule = list(schedule)
        self.rate_hz = float(rate_hz)
        self.realtime = realtime
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        streamed = dataclasses.replace(model, params=dataclasses.replace(model.params, rate_hz=self.rate_hz))
        self._frames = streamed.stream(self.schedule, duration_s, self._rng)
        self._period = 1.0 / (self.rate_hz * (1.0 + drift))
        self._jitter_s = float(jitter_s)
        self._t0 = float(t0)
        self._clock: Clock = clock or MonotonicClock()
        self._closed = threading.Event()

    def __iter__(self) -> Iterator[TactileFrame]:
        start = self._clock.now() if self.realtime else self._t0
        last = -math.inf
        for frame in self._frames:
            if self._closed.is_set():
                return
            t = start + frame.seq * self._period
            if self._jitter_s:
                t += abs(float(self._rng.normal(0.0, self._jitter_s)))
            t = max(t, last + 1e-6)
            last = t
            if self.realtime:
                wait = t - self._clock.now()
                if wait > 0 and self._closed.wait(wait):
                    return
                t = self._clock.now()
            yield TactileFrame(t, frame.taxels, frame.seq)

    def close(self) -> None:
        """Stop the stream (also wakes a real-time wait)."""
        self._closed.set()


def to_counts(
    taxels: ArrayLike, *, baseline: float = SIM_ADC_BASELINE, gain: float = SIM_ADC_GAIN
) -> NDArray[np.uint16]:
    """ADC counts (11, 5) for skin pressures: ``round(baseline + gain * p)``, clipped to 0..4095."""
    counts = np.rint(baseline + gain * np.nan_to_num(np.asarray(taxels, dtype=float)))
    adc: NDArray[np.uint16] = np.clip(counts, 0, 4095).astype(np.uint16)
    return adc


def sim_tare(*, baseline: float = SIM_ADC_BASELINE, gain: float = SIM_ADC_GAIN) -> Tare:
    """The tare that maps :func:`to_counts` back to skin pressures."""
    return Tare(baseline=np.full((11, 5), baseline), scale=np.full((11, 5), 1.0 / gain))


def encode_frames(
    frames: Iterable[TactileFrame], fmt: Literal["binary", "text"] = "binary", **counts_kwargs: float
) -> Iterator[tuple[float, bytes]]:
    """``(t, wire bytes)`` per frame, for a writer feeding a pty or a socket."""
    for frame in frames:
        counts = to_counts(frame.taxels, **counts_kwargs)
        data = encode_binary(frame.seq, counts) if fmt == "binary" else encode_text(counts)
        yield frame.t, data
