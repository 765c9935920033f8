"""A stand-in for the sensor board: the simulated skin as the board's bytes, with faults.

``tacnav fake-skin`` runs :class:`FakeSkin`: every frame period (about 20 ms
at 50 Hz, plus a few ms of USB jitter) it asks a hand
(:mod:`interfaces.tactile.fake_hand`) what it holds, renders the skin's
pressures with a participant's grip model, turns them into ADC counts
(:func:`~interfaces.tactile.sim_source.to_counts`: ``200 + 1000 * pressure``,
which :func:`~interfaces.tactile.sim_source.sim_tare` undoes) and encodes
them with the project's wire encoder (:mod:`interfaces.tactile.wire`) into
a port (:mod:`interfaces.tactile.fake_ports`): a pseudo-terminal or a
loopback TCP socket.

Faults (:class:`BoardFaults`), for rehearsals and tests:

* per frame, with a probability each: a burst of 1 to 64 random bytes before
  it (``garbage_rate``), the frame not sent although its sequence number is
  used (``drop_rate``: the host counts a gap), one byte of it flipped so its
  CRC fails (``crc_errors``, binary only);
* dead taxels: open (always the no-touch baseline) or short (full scale);
* ``unplug_after_s``: the port disappears for ``unplug_for_s`` (the board
  restarts on re-plug: sequence numbers from 0); ``stall_after_s``: the port
  stays but nothing is sent for ``stall_for_s`` (a hung firmware).

The fault times count from the hand's ``script_start`` (the fake skin's start
for a script or keys; each tactile trial's start when following a session's
prompts), once per script run. :class:`BoardStats` counts what was injected,
for comparison with the host decoder's :class:`~interfaces.tactile.wire.WireStats`.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from interfaces.clock import Clock, MonotonicClock
from interfaces.tactile.fake_hand import GripRenderer, Hand
from interfaces.tactile.serial_sensor import ADC_FULL_SCALE
from interfaces.tactile.sim_source import SIM_ADC_BASELINE, SIM_ADC_GAIN, to_counts
from interfaces.tactile.wire import N_COLS, N_ROWS, SEQ_MODULUS, encode_binary, encode_text

__all__ = [
    "BoardFaults", "BoardFrame", "BoardStats", "DeadTaxel", "FakeBoard", "FakeSkin", "FramePort", "parse_dead_taxel",
]

log = logging.getLogger(__name__)

_MAX_GARBAGE = 64  # bytes per burst
_MAX_BEHIND_PERIODS = 5  # further behind than this (the process was held up): skip ahead


class DeadTaxel(NamedTuple):
    """A broken taxel: ``kind`` "open" reads the no-touch baseline, "short" reads full scale."""

    row: int
    col: int
    kind: Literal["open", "short"] = "open"


class BoardFrame(NamedTuple):
    """One frame period's output: garbage before it, and the frame (None: dropped)."""

    garbage: bytes
    frame: bytes | None
    corrupted: bool = False

    @property
    def data(self) -> bytes:
        return self.garbage + (self.frame or b"")


def parse_dead_taxel(text: str) -> DeadTaxel:
    """``"ROW,COL"`` or ``"ROW,COL:open"`` / ``"ROW,COL:short"`` (rows 0..10, columns 0..4).

    Raises
    ------
    ValueError
        Naming the text and the expected form.
    """
    where, _, kind = text.partition(":")
    parts = where.split(",")
    try:
        row, col = (int(p) for p in parts)
    except ValueError:
        row = col = -1
    if not (0 <= row < N_ROWS and 0 <= col < N_COLS) or kind not in ("", "open", "short"):
        raise ValueError(f"dead taxel {text!r}: expected ROW,COL[:open|:short] with ROW 0..{N_ROWS - 1} "
                         f"and COL 0..{N_COLS - 1}, e.g. 3,2 or 7,4:short")
    return DeadTaxel(row, col, "short" if kind == "short" else "open")


def _probability(name: str, value: float) -> float:
    if not (math.isfinite(value) and 0.0 <= value <= 1.0):
        raise ValueError(f"{name} = {value!r}: expected a probability per frame in [0, 1]")
    return float(value)


def _duration(name: str, value: float | None, *, allow_inf: bool = False) -> float | None:
    if value is None:
        return None
    if math.isnan(value) or value < 0 or (math.isinf(value) and not allow_inf):
        raise ValueError(f"{name} = {value!r}: expected seconds >= 0" + (" (or inf)" if allow_inf else ""))
    return float(value)


@dataclass(frozen=True)
class BoardFaults:
    """What goes wrong on the fake board (see the module docstring); validated on creation.

    Attributes
    ----------
    garbage_rate, drop_rate, crc_errors : float
        Probability per frame, 0..1.
    dead_taxels : tuple of DeadTaxel
    unplug_after_s, stall_after_s : float or None
        Seconds from the script's start; None: never.
    unplug_for_s, stall_for_s : float
        How long, s; ``inf``: for good.
    """

    garbage_rate: float = 0.0
    drop_rate: float = 0.0
    crc_errors: float = 0.0
    dead_taxels: tuple[DeadTaxel, ...] = ()
    unplug_after_s: float | None = None
    unplug_for_s: float = 2.0
    stall_after_s: float | None = None
    stall_for_s: float = 2.0

    def __post_init__(self) -> None:
        for name in ("garbage_rate", "drop_rate", "crc_errors"):
            _probability(name, getattr(self, name))
        for name in ("unplug_after_s", "stall_after_s"):
            _duration(name, getattr(self, name))
        for name in ("unplug_for_s", "stall_for_s"):
            _duration(name, getattr(self, name), allow_inf=True)


@dataclass
class BoardStats:
    """What the fake board sent and injected (cumulative).

    Attributes
    ----------
    frames_sent : int
        Frames written to an attached host, corrupted ones included.
    frames_dropped : int
        Frames skipped on purpose (``drop_rate``); each is a sequence gap for the host.
    crc_corrupted : int
        Frames sent with a flipped byte (``crc_errors``).
    garbage_bytes : int
        Random bytes sent between frames (``garbage_rate``).
    unsent : int
        Frames made while no host had the port open, or that the port could
        not take (a host that stopped reading): lost, as on a USB CDC board.
    unplugs, stalls : int
        Faults started.
    """

    frames_sent: int = 0
    frames_dropped: int = 0
    crc_corrupted: int = 0
    garbage_bytes: int = 0
    unsent: int = 0
    unplugs: int = 0
    stalls: int = 0


class FramePort(Protocol):
    """Where the board's bytes go (:mod:`interfaces.tactile.fake_ports`).

    ``write`` returns False when the bytes were lost (no host attached, or
    its buffer is full); ``unplug`` makes the port disappear, ``plug`` brings
    it back under the same name.
    """

    @property
    def url(self) -> str: ...

    def attached(self) -> bool: ...

    def write(self, data: bytes) -> bool: ...

    def unplug(self) -> None: ...

    def plug(self) -> None: ...

    def close(self) -> None: ...


class FakeBoard:
    """Skin pressures in, the board's wire bytes out, with the per-frame faults.

    Parameters
    ----------
    fmt : {"binary", "text"}
    faults : BoardFaults
    rng : Generator
    baseline, gain : float
        ADC counts with no touch, and per unit of skin pressure.
    """

    def __init__(self, fmt: Literal["binary", "text"], faults: BoardFaults, rng: np.random.Generator, *,
                 baseline: float = SIM_ADC_BASELINE, gain: float = SIM_ADC_GAIN) -> None:
        if fmt not in ("binary", "text"):
            raise ValueError(f"wire format {fmt!r}: expected 'binary' or 'text'")
        if fmt == "text" and faults.crc_errors:
            raise ValueError("crc_errors needs the binary format: text lines carry no CRC")
        self.fmt = fmt
        self.faults = faults
        self.stats = BoardStats()
        self.seq = 0
        self._rng = rng
        self._baseline, self._gain = float(baseline), float(gain)
        self._dead = {kind: tuple(np.array([(d.row, d.col) for d in faults.dead_taxels if d.kind == kind]).T)
                      for kind in ("open", "short")}

    def restart(self) -> None:
        """A power cycle (re-plug): sequence numbers start again from 0."""
        self.seq = 0

    def counts(self, taxels: NDArray[np.float64]) -> NDArray[np.uint16]:
        """ADC counts (11, 5) for pressures (11, 5), dead taxels applied."""
        counts = to_counts(taxels, baseline=self._baseline, gain=self._gain)
        if self._dead["open"]:
            counts[self._dead["open"]] = np.uint16(round(self._baseline))
        if self._dead["short"]:
            counts[self._dead["short"]] = ADC_FULL_SCALE
        return counts

    def encode(self, taxels: NDArray[np.float64]) -> BoardFrame:
        """One frame period's bytes for pressures (11, 5), faults applied; advances ``seq``."""
        f, rng = self.faults, self._rng
        seq, self.seq = self.seq, (self.seq + 1) % SEQ_MODULUS
        garbage = b""
        if f.garbage_rate and rng.random() < f.garbage_rate:
            garbage = self._garbage()
        if f.drop_rate and rng.random() < f.drop_rate:
            return BoardFrame(garbage, None)
        counts = self.counts(taxels)
        frame = encode_binary(seq, counts) if self.fmt == "binary" else encode_text(counts)
        if f.crc_errors and rng.random() < f.crc_errors:
            corrupt = bytearray(frame)
            corrupt[int(rng.integers(5, len(frame) - 2))] ^= 0x01  # a value byte: the CRC no longer matches
            return BoardFrame(garbage, bytes(corrupt), corrupted=True)
        return BoardFrame(garbage, frame)

    def _garbage(self) -> bytes:
        n = int(self._rng.integers(1, _MAX_GARBAGE + 1))
        if self.fmt == "binary":
            # No 0xAA: a sync in the garbage would make the host take the next frame for a
            # truncated one and count a CRC error that was not injected.
            return self._rng.integers(0, 0xAA, size=n, dtype=np.uint8).tobytes()
        # Text: a line of noise of its own (no newline inside), so the next line survives.
        noise = self._rng.integers(0x0B, 0x7F, size=n, dtype=np.uint8).tobytes()
        return noise + b"\n"


@dataclass
class _Window:
    """A fault that starts ``after`` s into a script run (once per run) and lasts ``length`` s."""

    after: float | None
    length: float
    ends_at: float | None = None  # set while the fault is on
    ran_for: float | None = None  # the script start it last ran in

    @property
    def active(self) -> bool:
        return self.ends_at is not None

    def begins(self, now: float, script_start: float | None) -> bool:
        if self.after is None or self.active or script_start is None or script_start == self.ran_for:
            return False
        if now < script_start + self.after:
            return False
        self.ran_for, self.ends_at = script_start, now + self.length
        return True

    def ends(self, now: float) -> bool:
        if self.ends_at is None or now < self.ends_at:
            return False
        self.ends_at = None
        return True


class FakeSkin:
    """The fake board's frame loop: hand -> grip -> counts -> wire bytes -> port, at the board's rate.

    Parameters
    ----------
    port : FramePort
    board : FakeBoard
    hand : Hand
    renderer : GripRenderer
    rate_hz : float
        The board's frame rate, Hz.
    jitter_s : float
        Standard deviation of each frame's delay (USB and scheduling), s;
        frames are never early, and stay in order.
    rng : Generator
    clock : Clock, optional
        Monotonic by default.
    on_event : callable, optional
        ``on_event(message)`` for what the operator should see (host attached,
        unplugged, plugged in again, stalled, resumed).
    """

    def __init__(self, port: FramePort, board: FakeBoard, hand: Hand, renderer: GripRenderer, *,
                 rate_hz: float = 50.0, jitter_s: float = 0.002, rng: np.random.Generator,
                 clock: Clock | None = None, on_event: Callable[[str], None] | None = None) -> None:
        if not (math.isfinite(rate_hz) and 1.0 <= rate_hz <= 1000.0):
            raise ValueError(f"frame rate {rate_hz!r} Hz: expected 1 to 1000")
        if not (math.isfinite(jitter_s) and 0.0 <= jitter_s < 0.5 / rate_hz):
            raise ValueError(f"jitter {jitter_s!r} s: expected 0 to half a frame period ({0.5 / rate_hz:g} s)")
        self.port, self.board, self.hand, self.renderer = port, board, hand, renderer
        self.period_s = 1.0 / rate_hz
        self.jitter_s = float(jitter_s)
        self._rng = rng
        self._clock: Clock = clock or MonotonicClock()
        self._say = on_event or (lambda message: log.info("%s", message))
        faults = board.faults
        self._unplug = _Window(faults.unplug_after_s, faults.unplug_for_s)
        self._stall = _Window(faults.stall_after_s, faults.stall_for_s)
        self._attached = False

    def run(self, stop: threading.Event) -> None:
        """Send frames until ``stop`` is set (it also wakes the wait between frames)."""
        start = self._clock.now()
        k = 0
        while not stop.is_set():
            due = start + k * self.period_s
            if self.jitter_s:
                due += min(abs(float(self._rng.normal(0.0, self.jitter_s))), 0.45 * self.period_s)
            wait = due - self._clock.now()
            if wait > 0 and stop.wait(wait):
                break
            now = self._clock.now()
            if now - due > _MAX_BEHIND_PERIODS * self.period_s:  # held up: the board does not send a backlog
                start, k = now, 0
            self.tick(now)
            k += 1

    def tick(self, now: float) -> None:
        """One frame period at ``now``: faults, then one frame (if the port is there and not stalled)."""
        intent = self.hand.intent(now)
        self._faults(now)
        taxels = self.renderer.frame(now, intent)
        if self._unplug.active:
            return
        attached = self.port.attached()
        if attached != self._attached:
            self._attached = attached
            self._say(f"host {'opened' if attached else 'closed'} {self.port.url}")
        if self._stall.active:
            return
        out = self.board.encode(taxels)
        stats = self.board.stats
        if not attached or not self.port.write(out.data):
            stats.unsent += 1
            return
        stats.garbage_bytes += len(out.garbage)
        stats.frames_dropped += out.frame is None
        stats.frames_sent += out.frame is not None
        stats.crc_corrupted += out.corrupted

    def _faults(self, now: float) -> None:
        script_start = self.hand.script_start
        if self._unplug.begins(now, script_start):
            self.board.stats.unplugs += 1
            self.port.unplug()
            self._attached = False
            self._say(f"unplugged {self.port.url} for {self._unplug.length:g} s")
        elif self._unplug.ends(now):
            self.board.restart()
            self.port.plug()
            self._say(f"plugged in again on {self.port.url}")
        if self._stall.begins(now, script_start):
            self.board.stats.stalls += 1
            self._say(f"stalled: no frames for {self._stall.length:g} s")
        elif self._stall.ends(now):
            self._say("sending again after the stall")
