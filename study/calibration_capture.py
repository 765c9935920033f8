"""Calibration capture: the prompt timeline, and the windows and raw stream recorded along it.

The timeline (``[calibration]`` of the protocol gives every number)::

    for each intent, in the protocol's prompt order:
        "ready" countdown (countdown_s)
        samples_per_intent x ( "recording" window_s, then "rest" rest_between_samples_s )

Time is driven by the frames' own stamps, so the same code captures from the
real sensor in real time and from the simulated skin faster than real time.
Each recording is resampled by time to ``window_samples`` (45) frames with the
decoder's :func:`~interfaces.tactile.decoder.resample_window` (the paper's
windows), and the ``LEAD_IN_S`` before each prompt on the same grid (what the
hand did just before it: the responsive model's "before" frames). Every frame
is kept as well (the raw stream), so windows of any shape can be cut later.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from interfaces.types import Intent, TactileFrame, TactileSource
from study.errors import CalibrationError
from study.protocol import CalibrationSpec

__all__ = [
    "LEAD_IN_S",
    "CalibrationCapture",
    "CalibrationUI",
    "RecordSlot",
    "capture_calibration",
    "capture_windows",
    "prompt_timeline",
    "timeline_duration",
]

log = logging.getLogger(__name__)

#: Length of the lead-in kept before each prompt, s (0.4 s = 18 frames at 45 Hz).
LEAD_IN_S = 0.4


class RecordSlot(NamedTuple):
    """One recording in the prompt timeline, times relative to the first frame, s."""

    start: float
    end: float
    intent: Intent
    sample: int  # 1-based within its intent


def prompt_timeline(spec: CalibrationSpec, intents: Sequence[Intent] | None = None) -> list[RecordSlot]:
    """The recording slots, in order: per intent a countdown, then record/rest pairs.

    The simulated participant reads the same timeline to know what to do when.
    """
    out: list[RecordSlot] = []
    t = 0.0
    for intent in intents if intents is not None else spec.intents:
        t += spec.countdown_s
        for k in range(spec.samples_per_intent):
            out.append(RecordSlot(t, t + spec.window_s, intent, k + 1))
            t += spec.window_s + (spec.rest_between_samples_s if k < spec.samples_per_intent - 1 else 0.0)
    return out


def timeline_duration(spec: CalibrationSpec, intents: Sequence[Intent] | None = None) -> float:
    """Length of the prompt timeline, s (plus one frame of margin is the caller's)."""
    slots = prompt_timeline(spec, intents)
    return slots[-1].end if slots else 0.0


class CalibrationUI(Protocol):
    """What calibration needs from a screen (``study.ui.calibration_screen.CalibrationScreen``)."""

    def show_prompt(
        self, intent: str, *, stage: str, seconds_left: float, sample: int, total: int,
        intent_index: int | None = None, n_intents: int | None = None,
    ) -> list[str]: ...

    def ask_accept(
        self, accuracy: float, confusion: Any, *, labels: Sequence[str] | None = None, what: str = ...
    ) -> Any: ...


@dataclass
class CalibrationCapture:
    """Everything one pass through the prompts recorded.

    Attributes
    ----------
    X : ndarray of shape (n, window_samples, 11, 5), float32
        One window per recording (the paper's calibration windows).
    y : ndarray of shape (n,), int64 labels 0..4
    t_start : ndarray of shape (n,), float64
        Stamp of each recording's start, s (the sensor's clock).
    lead_in : ndarray of shape (n, round(LEAD_IN_S * sample_rate_hz), 11, 5), float32
        The frames just before each prompt, on the same grid as ``X``.
    stream_t : ndarray of shape (m,), float64
        Stamps of every frame received, s.
    stream_taxels : ndarray of shape (m, 11, 5), float32
        Those frames.
    """

    X: NDArray[np.float32]
    y: NDArray[np.int64]
    t_start: NDArray[np.float64]
    lead_in: NDArray[np.float32]
    stream_t: NDArray[np.float64]
    stream_taxels: NDArray[np.float32]


class _Stream:
    """The frames received so far, and windows resampled from them."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.frames: list[NDArray[np.float64]] = []

    def add(self, frame: TactileFrame) -> None:
        self.times.append(float(frame.t))
        self.frames.append(np.asarray(frame.taxels, dtype=np.float64))

    def window(self, end: float, length_s: float, n: int) -> NDArray[np.float64]:
        """``n`` frames on the grid ending at ``end`` (the first frame held before the stream began)."""
        from interfaces.tactile.decoder import resample_window

        times = np.asarray(self.times)
        lo = max(int(np.searchsorted(times, end - length_s, side="right")) - 2, 0)
        hi = min(int(np.searchsorted(times, end, side="left")) + 2, len(times))
        if hi - lo < 2:
            return np.repeat(self.frames[lo][None], n, axis=0)
        return resample_window(times[lo:hi], np.stack(self.frames[lo:hi]), end, length_s, n)


def capture_calibration(
    frames: Iterator[TactileFrame] | TactileSource,
    spec: CalibrationSpec,
    ui: CalibrationUI,
    intents: Sequence[Intent] | None = None,
    *,
    redraw_s: float = 0.1,
) -> CalibrationCapture:
    """Follow the prompts on a frame stream: one window per recording slot, its lead-in, every frame.

    Parameters
    ----------
    frames : iterator of TactileFrame
        The sensor (or simulated skin); its stamps drive the prompts.
    spec : CalibrationSpec
    ui : CalibrationUI
        Called at every stage change and every ``redraw_s`` of frame time.
    intents : sequence of Intent, optional
        Only these (a redo); default all, in the protocol's order.

    Raises
    ------
    CalibrationError
        If the stream ends early or the experimenter aborts.
    """
    slots = prompt_timeline(spec, intents)
    order = list(intents if intents is not None else spec.intents)
    n, n_lead = spec.window_samples, round(LEAD_IN_S * spec.sample_rate_hz)
    X = np.empty((len(slots), n, 11, 5), dtype=np.float32)
    lead = np.empty((len(slots), n_lead, 11, 5), dtype=np.float32)
    stream = _Stream()
    t0: float | None = None
    i = 0
    last_draw = -np.inf
    drawn_recording = -1  # the slot whose "recording" prompt was shown
    for frame in frames:
        stream.add(frame)
        t0 = frame.t if t0 is None else t0
        rel = frame.t - t0
        slot = slots[i]
        recording = slot.start <= rel
        stage = "recording" if recording else ("ready" if slot.sample == 1 else "rest")
        if frame.t - last_draw >= redraw_s or (recording and drawn_recording != i):
            last_draw = frame.t
            drawn_recording = i if recording else drawn_recording
            _show_prompt(ui, slot, stage, (slot.end if recording else slot.start) - rel, spec, order)
        if recording and rel >= slot.end:
            X[i] = stream.window(t0 + slot.end, spec.window_s, n)
            lead[i] = stream.window(t0 + slot.start, n_lead / spec.sample_rate_hz, n_lead)
            i += 1
            if i == len(slots):
                return CalibrationCapture(
                    X=X,
                    y=np.array([s.intent.label for s in slots], dtype=np.int64),
                    t_start=np.array([t0 + s.start for s in slots], dtype=np.float64),
                    lead_in=lead,
                    stream_t=np.asarray(stream.times, dtype=np.float64),
                    stream_taxels=np.stack(stream.frames).astype(np.float32),
                )
    raise CalibrationError(f"the tactile stream ended after {i} of {len(slots)} calibration windows")


def _show_prompt(ui: CalibrationUI, slot: RecordSlot, stage: str, seconds_left: float, spec: CalibrationSpec,
                 order: Sequence[Intent]) -> None:
    """Show ``slot``'s prompt at ``stage``; raises CalibrationError when the experimenter aborts."""
    actions = ui.show_prompt(
        slot.intent.value, stage=stage, seconds_left=seconds_left,
        sample=slot.sample, total=spec.samples_per_intent,
        intent_index=order.index(slot.intent) + 1, n_intents=len(order),
    )
    if "abort" in actions:
        raise CalibrationError("calibration aborted by the experimenter")


def capture_windows(
    frames: Iterator[TactileFrame] | TactileSource,
    spec: CalibrationSpec,
    ui: CalibrationUI,
    intents: Sequence[Intent] | None = None,
    *,
    redraw_s: float = 0.1,
) -> tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.float64]]:
    """Capture one window per recording slot from a frame stream (:func:`capture_calibration`).

    Returns
    -------
    X : ndarray of shape (n, window_samples, 11, 5), float32
    y : ndarray of shape (n,), int64 labels 0..4
    t_start : ndarray of shape (n,), float64
        Stamp of each window's start, s (the sensor's clock).

    Raises
    ------
    CalibrationError
        If the stream ends early or the experimenter aborts.
    """
    capture = capture_calibration(frames, spec, ui, intents, redraw_s=redraw_s)
    return capture.X, capture.y, capture.t_start
