"""A per-participant grip model of the tactile skin: a realistic stand-in for real data.

A hand wraps the handle: a palm patch, four fingers around the far side, a
thumb on the near side. Each intent changes where and how hard the hand
presses (push = heel of the palm, pull = finger hook, twist = a couple of
patches at opposite ends of the handle). Physics included: the participant's
own grip angle and pattern placement; constant palm contact in every touching
state (why ``speed_up`` is confused with ``neutral``); a trial-to-trial
rotation of the whole grip (continuous, sub-row); per-trial force scaling;
onset jitter with a finite rise time; crosstalk along the row and column
stripes of the resistive grid; per-frame sensor noise; a reading floor at
zero. ``intent=None`` means the hand is off the handle. Parameters:
:class:`~interfaces.tactile.skin_params.SkinParams`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from interfaces.tactile.skin_params import DEFAULT_SKIN, Patch, SkinParams, as_generator, render, smoothstep
from interfaces.types import INTENT_LABELS, Intent, TactileFrame

__all__ = ["GripModel", "Hold", "SimulatedSkin", "grip_dataset", "participant_grip"]


def _canonical_hand(params: SkinParams) -> dict[Intent, tuple[Patch, ...]]:
    """Patches per intent; the first three (palm, fingers, thumb) are the constant hold."""
    hold = (
        Patch(0.0, 2.0, params.palm_pressure, 1.0, 1.1),  # palm on top
        Patch(3.5, 2.0, params.finger_pressure, 0.9, 1.2),  # fingers round the far side
        Patch(-2.5, 1.0, params.thumb_pressure, 0.7, 0.7),  # thumb on the near side
    )
    extra = params.intent_pressure
    return {
        Intent.NEUTRAL: hold,
        Intent.SPEED_UP: (*hold, Patch(-0.7, 2.0, extra, 0.8, 1.0)),  # push: heel of the palm
        Intent.STOP: (*hold, Patch(3.8, 2.0, extra, 0.8, 1.3)),  # pull: fingers hook
        Intent.TURN_LEFT: (*hold, Patch(-1.0, 0.4, extra, 0.8, 0.7), Patch(4.3, 3.6, extra, 0.8, 0.7)),
        Intent.TURN_RIGHT: (*hold, Patch(-1.0, 3.6, extra, 0.8, 0.7), Patch(4.3, 0.4, extra, 0.8, 0.7)),
    }


_N_HOLD = 3  # the first patches of every intent are the constant hold (palm, fingers, thumb)


@dataclass(frozen=True)
class Hold:
    """One placement of the hand on the handle (a trial, or a re-grip).

    Attributes
    ----------
    rotation : float
        Rotation of the whole grip, rows (continuous).
    force : float
        Force factor of the whole hand.
    jitter : ndarray of shape (n_patches, 3)
        Standard-normal draws per patch: row offset, column offset, log-force,
        scaled by the ``trial_*`` parameters.
    """

    rotation: float
    force: float
    jitter: NDArray[np.float64] = field(repr=False)


def own_patches(
    rng: np.random.Generator, p: SkinParams, hand: Mapping[Intent, tuple[Patch, ...]], n_hold: int = _N_HOLD
) -> dict[Intent, tuple[Patch, ...]]:
    """One participant's patches of a hand layout: each patch's placement and force drawn round the layout's.

    The first ``n_hold`` patches of ``hand[NEUTRAL]`` are the constant hold,
    drawn once and shared by every intent; each intent adds its own patches
    after its first ``n_hold``.
    """

    def own(patch: Patch) -> Patch:
        return Patch(
            patch.row + rng.normal(0.0, p.participant_jitter_rows),
            float(np.clip(patch.col + rng.normal(0.0, p.participant_jitter_cols), 0.0, p.cols - 1.0)),
            patch.force * float(np.exp(rng.normal(0.0, p.participant_force_log_std))),
            patch.sigma_row,
            patch.sigma_col,
        )

    hold = tuple(own(patch) for patch in hand[Intent.NEUTRAL][:n_hold])  # the same hand in every intent
    return {intent: hold + tuple(own(patch) for patch in hand[intent][n_hold:]) for intent in INTENT_LABELS}


@dataclass(frozen=True)
class GripModel:
    """One participant's grip on the handle.

    Build it with :meth:`for_participant`; render windows (:meth:`window`,
    :meth:`dataset`), single frames (:meth:`frame`) or a frame stream for an
    intent schedule (:meth:`stream`).

    Attributes
    ----------
    params : SkinParams
    grip_row : float
        The participant's grip angle, in rows from row 0.
    patches : dict of Intent to tuple of Patch
        The participant's contact patches per intent (rows relative to
        ``grip_row``).
    """

    params: SkinParams
    grip_row: float
    patches: dict[Intent, tuple[Patch, ...]] = field(repr=False)

    @classmethod
    def for_participant(
        cls, seed: int | np.random.Generator | None = None, params: SkinParams = DEFAULT_SKIN
    ) -> GripModel:
        """Draw a participant: grip angle uniform round the handle, own patch placement and forces."""
        rng = as_generator(seed)
        grip_row = float(rng.uniform(0.0, params.rows))
        return cls(params=params, grip_row=grip_row, patches=own_patches(rng, params, _canonical_hand(params)))

    # -- maps -------------------------------------------------------------

    def draw_hold(self, rng: np.random.Generator) -> Hold:
        """A new hand placement (a trial, or a re-grip after a release)."""
        p = self.params
        n_slots = max(len(v) for v in self.patches.values())
        return Hold(
            rotation=float(rng.normal(0.0, p.grip_rotation_std_rows)),
            force=float(np.exp(rng.normal(0.0, p.trial_force_log_std))),
            jitter=rng.standard_normal((n_slots, 3)),
        )

    def pressure_map(self, intent: Intent | None, hold: Hold | None = None) -> NDArray[np.float64]:
        """Noise-free contact pressure (rows, cols) of a held intent; zeros for ``None`` (released).

        ``hold`` (default: the nominal hold, no rotation or jitter) places the hand.
        """
        p = self.params
        if intent is None:
            return np.zeros((p.rows, p.cols))
        patches = self.patches[Intent(intent)]
        if hold is None:
            return render(patches, p.rows, p.cols, self.grip_row)
        placed = []
        for k, patch in enumerate(patches):
            jr, jc, jf = hold.jitter[k]
            log_sd = p.trial_patch_force_log_std if k < _N_HOLD else p.trial_intent_force_log_std
            placed.append(Patch(
                patch.row + jr * p.trial_patch_jitter_rows,
                patch.col + jc * p.trial_patch_jitter_cols,
                patch.force * float(np.exp(jf * log_sd)),
                patch.sigma_row,
                patch.sigma_col,
            ))
        return hold.force * render(placed, p.rows, p.cols, self.grip_row + hold.rotation)

    def sense(self, pressure: ArrayLike, rng: np.random.Generator) -> NDArray[np.float64]:
        """What the sensor reads for a contact pressure (..., rows, cols): tremor, crosstalk, noise, floor at 0."""
        p = self.params
        x = np.asarray(pressure, dtype=np.float64)
        x = x * (1.0 + rng.normal(0.0, p.tremor_std, size=x.shape[:-2] + (1, 1)))
        ghost = p.crosstalk * (x.mean(axis=-1, keepdims=True) + x.mean(axis=-2, keepdims=True))
        x = x + ghost + rng.normal(0.0, p.noise_std, size=x.shape)
        floored: NDArray[np.float64] = np.maximum(x, 0.0)
        return floored

    # -- frames, windows, streams -------------------------------------------

    def frame(
        self,
        intent: Intent | None,
        since_onset_s: float,
        rng: np.random.Generator,
        *,
        previous: Intent | None = Intent.NEUTRAL,
        hold: Hold | None = None,
    ) -> NDArray[np.float64]:
        """One sensed frame (rows, cols), ``since_onset_s`` after changing from ``previous`` to ``intent``.

        The contact blends from ``previous`` to ``intent`` with a smooth step
        of ``rise_time_s``; ``None`` is a released hand (only sensor noise).
        Pass the same ``hold`` (:meth:`draw_hold`) for frames of one grip.
        """
        ramp = float(smoothstep(since_onset_s / self.params.rise_time_s))
        a = self.pressure_map(previous, hold)
        b = self.pressure_map(intent, hold)
        return self.sense(a + ramp * (b - a), rng)

    def window(self, intent: Intent, rng: np.random.Generator) -> NDArray[np.float64]:
        """One calibration window (window_frames, rows, cols) of ``intent``, from a neutral hold."""
        p = self.params
        hold = self.draw_hold(rng)
        onset = rng.uniform(-p.onset_jitter_s, p.onset_jitter_s)
        t = np.arange(p.window_frames) / p.rate_hz
        ramp = smoothstep((t - onset) / p.rise_time_s)[:, None, None]
        a = self.pressure_map(Intent.NEUTRAL, hold)
        b = self.pressure_map(intent, hold)
        return self.sense(a[None] + ramp * (b - a)[None], rng)

    def dataset(
        self, seed: int | np.random.Generator | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """A calibration set: ``n_per_intent`` windows per intent.

        Returns
        -------
        X : ndarray of shape (5 * n_per_intent, window_frames, rows, cols)
        y : ndarray of shape (5 * n_per_intent,), int labels 0..4, grouped by intent
        """
        rng = as_generator(seed)
        y = np.repeat(np.arange(len(INTENT_LABELS), dtype=np.int64), self.params.n_per_intent)
        X = np.stack([self.window(INTENT_LABELS[label], rng) for label in y])
        return X, y

    def stream(
        self,
        schedule: Iterable[tuple[float, Intent | None]],
        duration_s: float,
        seed: int | np.random.Generator | None = None,
        *,
        t0: float = 0.0,
    ) -> Iterator[TactileFrame]:
        """Frames at ``rate_hz`` following an intent schedule.

        Parameters
        ----------
        schedule : iterable of (start_s, intent or None)
            Segments, start relative to ``t0``; ``None`` is a released hand.
            The hand is released before the first segment.
        duration_s : float
            Length of the stream, s.
        seed : int or Generator, optional
        t0 : float
            Time stamp of the first frame, s.

        Yields
        ------
        TactileFrame
            ``t = t0 + n / rate_hz``, ``seq = n``. A segment that starts from
            a released hand re-grips (:meth:`draw_hold`); otherwise the hold is
            kept. Pressure blends over ``rise_time_s`` at every change.
        """
        rng = as_generator(seed)
        p = self.params
        segments = sorted(schedule, key=lambda seg: seg[0])
        n_frames = int(math.floor(duration_s * p.rate_hz + 1e-9))
        prev_map = cur_map = np.zeros((p.rows, p.cols))
        onset = -math.inf
        hold = self.draw_hold(rng)
        current: Intent | None = None
        k = 0
        for n in range(n_frames):
            t = n / p.rate_hz
            while k < len(segments) and segments[k][0] <= t:
                start, intent = segments[k]
                ramp = float(smoothstep((t - onset) / p.rise_time_s))
                prev_map = prev_map + ramp * (cur_map - prev_map)  # where the hand is now
                if current is None and intent is not None:
                    hold = self.draw_hold(rng)
                current = None if intent is None else Intent(intent)
                cur_map = self.pressure_map(current, hold)
                onset = start
                k += 1
            ramp = float(smoothstep((t - onset) / p.rise_time_s))
            yield TactileFrame(t0 + t, self.sense(prev_map + ramp * (cur_map - prev_map), rng), n)


class SimulatedSkin:
    """A :class:`~interfaces.types.TactileSource` replaying a grip model's stream.

    Frames come as fast as they are consumed (the time stamps follow
    ``rate_hz``); pace them with the caller's clock if needed.
    """

    def __init__(
        self,
        model: GripModel,
        schedule: Iterable[tuple[float, Intent | None]],
        duration_s: float,
        seed: int | np.random.Generator | None = None,
        *,
        t0: float = 0.0,
    ) -> None:
        self._frames = model.stream(schedule, duration_s, seed, t0=t0)
        self._closed = False

    def __iter__(self) -> Iterator[TactileFrame]:
        while not self._closed:
            try:
                yield next(self._frames)
            except StopIteration:
                return

    def close(self) -> None:
        """Stop the stream; further iteration yields nothing."""
        self._closed = True


def participant_grip(participant: int, params: SkinParams = DEFAULT_SKIN) -> GripModel:
    """The grip model of simulated participant number ``participant`` (stable across versions)."""
    return GripModel.for_participant(np.random.default_rng([participant, 0x6772]), params)


def grip_dataset(
    participant: int, seed: int | None = None, params: SkinParams = DEFAULT_SKIN
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Calibration set (200, 45, 11, 5), labels (200,) of simulated participant ``participant``.

    The participant's grip is :func:`participant_grip`; the trials come from
    ``seed`` (default: the participant number too).
    """
    model = participant_grip(participant, params)
    return model.dataset(np.random.default_rng([participant if seed is None else seed, 0x7472]))
