"""The serial tactile sensor: port URL in, tared :class:`TactileFrame` out.

pyserial's ``serial_for_url`` opens the port, so a device path
(``/dev/ttyACM0``), a TCP bridge (``socket://host:port``) and the loopback
(``loop://``) all work. Bytes go through the incremental decoders of
:mod:`interfaces.tactile.wire`; each frame is stamped with the monotonic time
at which its last byte was read, tared (baseline subtracted, per-taxel scale)
and returned. A port that disappears raises :class:`SensorDisconnectedError`
and a port that delivers no valid frame for ``timeout_s``
raises :class:`SensorTimeoutError` (default 0.12 s): reads never block longer
(plus one 20 ms poll).
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from interfaces.clock import Clock, MonotonicClock
from interfaces.compat import Self
from interfaces.errors import SensorDisconnectedError, SensorTimeoutError
from interfaces.tactile.wire import N_COLS, N_ROWS, RawFrame, WireStats, make_decoder
from interfaces.types import TactileFrame

__all__ = ["ADC_FULL_SCALE", "SerialTactileSensor", "Tare", "compute_tare"]

logger = logging.getLogger(__name__)

ADC_FULL_SCALE = 4095  # the F030's 12-bit ADC
_SHAPE = (N_ROWS, N_COLS)
_READ_POLL_S = 0.02  # one read waits at most this long, so timeouts overshoot by <= 20 ms


@dataclass(frozen=True)
class Tare:
    """Baseline and per-taxel scale: ``pressure = (counts - baseline) * scale``.

    Attributes
    ----------
    baseline : ndarray of shape (11, 5)
        Mean ADC counts with nothing touching the skin.
    scale : ndarray of shape (11, 5)
        Pressure units per ADC count; 0 for a dead taxel, so it reads 0.
    saturated : tuple of (row, col)
        Taxels pinned at full scale during the baseline (a short circuit).
    """

    baseline: NDArray[np.float64] = field(default_factory=lambda: np.zeros(_SHAPE))
    scale: NDArray[np.float64] = field(default_factory=lambda: np.full(_SHAPE, 1.0 / ADC_FULL_SCALE))
    saturated: tuple[tuple[int, int], ...] = ()

    def __post_init__(self) -> None:
        for name in ("baseline", "scale"):
            arr = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), _SHAPE).copy()
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"tare {name} must be finite, got {arr!r}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def apply(self, counts: ArrayLike) -> NDArray[np.float64]:
        """Tared pressures (11, 5) from raw counts (11, 5); may be slightly negative (noise)."""
        return (np.asarray(counts, dtype=float) - self.baseline) * self.scale


def compute_tare(
    frames: ArrayLike,
    *,
    scale: ArrayLike | float = 1.0 / ADC_FULL_SCALE,
    full_scale: int = ADC_FULL_SCALE,
    rail_counts: float = 2.0,
) -> Tare:
    """Build a :class:`Tare` from frames recorded with nothing touching the skin.

    Parameters
    ----------
    frames : array_like of shape (n, 11, 5)
        Raw ADC counts, n >= 1.
    scale : float or array_like of shape (11, 5)
        Pressure units per count (per-taxel gains from a calibration, or one
        number for all).
    full_scale : int
        ADC full scale, counts.
    rail_counts : float
        A taxel whose baseline is within this many counts of full scale is
        saturated (short circuit) and gets scale 0.
    """
    arr = np.asarray(frames, dtype=float)
    if arr.ndim != 3 or arr.shape[1:] != _SHAPE or arr.shape[0] < 1:
        raise ValueError(f"tare frames must have shape (n >= 1, 11, 5), got {arr.shape!r}")
    baseline = arr.mean(axis=0)
    saturated_mask = baseline >= full_scale - rail_counts
    gains = np.broadcast_to(np.asarray(scale, dtype=float), _SHAPE).copy()
    gains[saturated_mask] = 0.0
    saturated = tuple((int(r), int(c)) for r, c in zip(*np.nonzero(saturated_mask), strict=True))
    if saturated:
        logger.warning("tactile taxels saturated at tare (dead): %s", saturated)
    return Tare(baseline=baseline, scale=gains, saturated=saturated)


class SerialTactileSensor:
    """A tactile skin on a serial port (a :class:`~interfaces.types.TactileSource`).

    Parameters
    ----------
    url : str
        pyserial port URL: ``/dev/ttyACM0``, ``socket://127.0.0.1:7000``, ``loop://``.
    baudrate : int
        Ignored by USB CDC ports and sockets; set for real UARTs.
    wire : {"auto", "binary", "text"}
        Framing (see :mod:`interfaces.tactile.wire`); "auto" detects it.
    timeout_s : float
        No valid frame for this long raises :class:`SensorTimeoutError`, s
        (0.12 s: 6 frame periods at 50 Hz, so silence is reported within 200 ms).
    tare : Tare, optional
        Baseline and scale; default: zero baseline, counts / 4095.
    clock : Clock, optional
        Arrival time stamps and timeouts; default the monotonic clock.
    min_response_counts : float
        A taxel whose reading never moved by more than this many counts since
        the tare, while some other taxel did, is reported dead.
    port_options : dict, optional
        Extra keyword arguments for ``serial.serial_for_url``.
    """

    def __init__(
        self,
        url: str,
        *,
        baudrate: int = 115200,
        wire: str = "auto",
        timeout_s: float = 0.12,
        tare: Tare | None = None,
        clock: Clock | None = None,
        min_response_counts: float = 50.0,
        port_options: dict[str, Any] | None = None,
    ) -> None:
        if not timeout_s > 0:
            raise ValueError(f"sensor timeout {timeout_s!r} must be a positive number of seconds")
        import serial  # pyserial; imported here so `import interfaces` stays bare

        self.url = url
        self.timeout_s = float(timeout_s)
        self.tare = tare or Tare()
        self.min_response_counts = float(min_response_counts)
        self._clock: Clock = clock or MonotonicClock()
        self._decoder = make_decoder(wire)
        self._pending: deque[tuple[float, RawFrame]] = deque()
        self._serial_exception = serial.SerialException
        self._closed = False
        self._last_t = -float("inf")
        self._reset_response()
        try:
            self._port = serial.serial_for_url(
                url, baudrate=baudrate, timeout=_READ_POLL_S, **(port_options or {})
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise SensorDisconnectedError(f"cannot open tactile sensor port {url!r}: {exc}") from exc
        logger.info("tactile sensor opened on %s (wire=%s)", url, wire)

    # -- state ---------------------------------------------------------------
    @property
    def stats(self) -> WireStats:
        """The wire decoder's counters (bad CRC, wrong length, gaps, ...)."""
        return self._decoder.stats

    @property
    def dead_taxels(self) -> list[tuple[int, int]]:
        """Taxels (row, col) saturated at tare, or silent while others responded."""
        dead = set(self.tare.saturated)
        if self._cmin is not None and self._cmax is not None:
            span = self._cmax - self._cmin
            if span.max() > self.min_response_counts:
                rows, cols = np.nonzero(span <= self.min_response_counts)
                dead.update(zip(rows.tolist(), cols.tolist(), strict=True))
        return sorted(dead)

    def _reset_response(self, start: NDArray[np.float64] | None = None) -> None:
        """Restart the per-taxel reading range (from the tare's baseline, if given)."""
        self._cmin: NDArray[np.float64] | None = None if start is None else start.copy()
        self._cmax: NDArray[np.float64] | None = None if start is None else start.copy()

    # -- reading -------------------------------------------------------------
    def read_raw(self) -> tuple[float, RawFrame]:
        """The next valid frame as ``(arrival time s, RawFrame)``, untared.

        Raises
        ------
        SensorDisconnectedError
            The port disappeared (or was closed).
        SensorTimeoutError
            No valid frame arrived within ``timeout_s``.
        """
        if self._closed:
            raise SensorDisconnectedError(f"tactile sensor on {self.url!r} is closed")
        deadline = self._clock.now() + self.timeout_s
        received = 0
        while not self._pending:
            # Read before judging the deadline: after this thread was held up, the bytes
            # already waiting count; only a port that delivers no valid frame times out.
            try:
                data = self._port.read(max(1, self._port.in_waiting))
            except (self._serial_exception, OSError) as exc:
                raise SensorDisconnectedError(f"tactile sensor port {self.url!r} disconnected: {exc}") from exc
            if data:
                received += len(data)
                now = self._clock.now()
                for frame in self._decoder.feed(data):
                    # Frames completed by one read share its arrival time; 1 us apart keeps stamps increasing.
                    self._last_t = max(now, self._last_t + 1e-6)
                    self._pending.append((self._last_t, frame))
            if not self._pending and self._clock.now() >= deadline:
                raise SensorTimeoutError(
                    f"no valid tactile frame from {self.url!r} for {self.timeout_s:g} s "
                    f"({received} bytes received; {self.stats})"
                )
        t, frame = self._pending.popleft()
        counts = frame.values.astype(float)
        if self._cmin is None or self._cmax is None:
            self._cmin, self._cmax = counts.copy(), counts.copy()
        else:
            np.minimum(self._cmin, counts, out=self._cmin)
            np.maximum(self._cmax, counts, out=self._cmax)
        return t, frame

    def read_frame(self) -> TactileFrame:
        """The next tared frame (same errors as :meth:`read_raw`)."""
        t, frame = self.read_raw()
        return TactileFrame(t, self.tare.apply(frame.values), frame.seq)

    def __iter__(self) -> Iterator[TactileFrame]:
        while True:
            yield self.read_frame()

    def record_tare(
        self, n_frames: int = 50, *, scale: ArrayLike | float | None = None
    ) -> Tare:
        """Record ``n_frames`` with no touch, make them the tare, and return it.

        Parameters
        ----------
        n_frames : int
            Frames to average (50 is about 1 s).
        scale : float or array_like of shape (11, 5), optional
            Per-taxel pressure units per count; default keeps the current scale.
        """
        if n_frames < 1:
            raise ValueError(f"tare needs at least one frame, got n_frames={n_frames!r}")
        counts = np.stack([self.read_raw()[1].values for _ in range(n_frames)])
        self.tare = compute_tare(counts, scale=self.tare.scale if scale is None else scale)
        self._reset_response(np.asarray(self.tare.baseline, dtype=float))
        return self.tare

    def reset_input(self) -> None:
        """Discard bytes and frames already received (after a pause, say)."""
        self._pending.clear()
        try:
            self._port.reset_input_buffer()
        except (self._serial_exception, OSError) as exc:
            raise SensorDisconnectedError(f"tactile sensor port {self.url!r} disconnected: {exc}") from exc

    # -- lifetime ------------------------------------------------------------
    def close(self) -> None:
        """Close the port (idempotent)."""
        if not self._closed:
            self._closed = True
            try:
                self._port.close()
            except (self._serial_exception, OSError):  # already gone: nothing to release
                logger.debug("closing %s failed", self.url, exc_info=True)

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
