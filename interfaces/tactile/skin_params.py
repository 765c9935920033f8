"""What the simulated skin's two generators share: the parameters, the skin's geometry, contact patches.

:class:`SkinParams` (frozen, so an evaluation can report it with
:func:`dataclasses.asdict`) holds every parameter of both generators, the
paper-style dataset (:mod:`interfaces.tactile.skin_paper`) and the grip model
(:mod:`interfaces.tactile.skin_grip`). Both draw pressure as Gaussian contact
patches (:class:`Patch`, :func:`render`) on the cylinder.

Geometry: 11 rows around the circumference (rows wrap; one row is
pi * 74 mm / 11 = 21 mm of arc) and 5 columns along the 150 mm axis.
A frame is an ``(rows, cols)`` float array of tared pressure (1.0 = a firm
press on one taxel).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["DEFAULT_SKIN", "Patch", "SkinParams", "as_generator", "render", "smoothstep", "total_pressure"]


@dataclass(frozen=True, slots=True)
class SkinParams:
    """Every parameter of the simulated skin (units in the names/comments).

    Attributes
    ----------
    rows, cols : int
        Skin size (rows around the circumference, columns along the axis).
    rate_hz : float
        Frame rate of windows and streams, Hz.
    window_frames : int
        Frames per calibration window (45 at 45 Hz = one second).
    n_per_intent : int
        Calibration windows per intent (40 gives 200 windows).
    paper_max_shift_rows : int
        Paper-style set: each window is rolled by an integer shift drawn
        uniformly from ``-paper_max_shift_rows .. paper_max_shift_rows``.
    paper_noise_std : float
        Paper-style set: per-frame Gaussian noise, same units as the pattern
        (peak 1.0).
    paper_trial_noise_std : float
        Paper-style set: Gaussian noise drawn once per window (a fixed
        per-trial deviation of the pattern), same units.
    paper_onset_max_s : float
        Paper-style set: the press starts (from rest) at a time uniform in
        ``[0, paper_onset_max_s]`` after the window start, s.
    paper_rise_min_s, paper_rise_max_s : float
        Paper-style set: the press reaches its force over a rise time uniform
        in ``[paper_rise_min_s, paper_rise_max_s]`` (smooth step), s.
    paper_force_fluct_std : float
        Paper-style set: slow fluctuation of the grip force, a fraction of the
        force (standard deviation of the stationary process).
    paper_force_fluct_hz : float
        Paper-style set: corner frequency of that fluctuation (first-order
        low-pass of white noise, i.e. an AR(1) process at ``rate_hz``), Hz.
    grip_rotation_std_rows : float
        Trial-to-trial rotation of the whole grip around the handle, standard
        deviation in rows (continuous).
    participant_jitter_rows, participant_jitter_cols : float
        Per-participant placement of each contact patch, standard deviation
        in rows / columns.
    participant_force_log_std : float
        Per-participant, per-patch force factor, log-normal sigma.
    trial_force_log_std : float
        Per-trial force factor of the whole hand, log-normal sigma.
    trial_patch_jitter_rows, trial_patch_jitter_cols : float
        Per-trial placement of each patch (the hand is not a rigid stamp),
        standard deviation in rows / columns.
    trial_patch_force_log_std : float
        Per-trial force of each hold patch, log-normal sigma.
    trial_intent_force_log_std : float
        Per-trial force of each patch an intent adds (how hard this push,
        pull or twist is), log-normal sigma. The draw belongs to the patch's
        slot (its index in the intent's patches, :meth:`GripModel.draw_hold`),
        so intents whose extra patches share a slot are pressed weakly or
        firmly together within one placement of the hand.
    palm_pressure, finger_pressure, thumb_pressure : float
        The constant hold (palm, fingers, thumb) present in every touching
        state; intents add to it.
    intent_pressure : float
        Force of each patch an intent adds to the hold (push, pull, twist).
    onset_jitter_s : float
        Calibration windows: the intent's onset relative to the window start
        is uniform in ``[-onset_jitter_s, +onset_jitter_s]``, s.
    rise_time_s : float
        Time for a pressure change to complete (smooth step), s.
    crosstalk : float
        Fraction of the row-stripe mean and of the column-stripe mean added to
        every taxel (ghosting of a resistive grid).
    noise_std : float
        Per-frame, per-taxel Gaussian sensor noise.
    tremor_std : float
        Per-frame common-mode force fluctuation (fraction of the pressure).
    """

    rows: int = 11
    cols: int = 5
    rate_hz: float = 45.0
    window_frames: int = 45
    n_per_intent: int = 40
    paper_max_shift_rows: int = 3
    paper_noise_std: float = 0.3
    paper_trial_noise_std: float = 0.3
    paper_onset_max_s: float = 0.2
    paper_rise_min_s: float = 0.1
    paper_rise_max_s: float = 0.3
    paper_force_fluct_std: float = 0.1
    paper_force_fluct_hz: float = 2.0
    grip_rotation_std_rows: float = 1.5
    participant_jitter_rows: float = 0.5
    participant_jitter_cols: float = 0.3
    participant_force_log_std: float = 0.25
    trial_force_log_std: float = 0.15
    trial_patch_jitter_rows: float = 0.4
    trial_patch_jitter_cols: float = 0.3
    trial_patch_force_log_std: float = 0.2
    trial_intent_force_log_std: float = 0.4
    palm_pressure: float = 0.5
    finger_pressure: float = 0.35
    thumb_pressure: float = 0.25
    intent_pressure: float = 0.45
    onset_jitter_s: float = 0.3
    rise_time_s: float = 0.2
    crosstalk: float = 0.08
    noise_std: float = 0.06
    tremor_std: float = 0.03


DEFAULT_SKIN = SkinParams()


def total_pressure(frames: ArrayLike) -> NDArray[np.float64] | float:
    """Sum of all taxels of a frame (rows, cols) or of each frame in (..., rows, cols).

    The tactile controller treats a total below its threshold as a released grip.
    """
    x = np.asarray(frames, dtype=np.float64)
    if x.ndim < 2:
        raise ValueError(f"frames must have shape (..., rows, cols), got shape {x.shape!r}")
    total = x.sum(axis=(-2, -1))
    return float(total) if total.ndim == 0 else total


@dataclass(frozen=True, slots=True)
class Patch:
    """A Gaussian contact patch: centre (row, col), force, spread (rows, cols)."""

    row: float
    col: float
    force: float
    sigma_row: float = 0.9
    sigma_col: float = 0.8


def render(patches: Iterable[Patch], rows: int, cols: int, rotation: float = 0.0) -> NDArray[np.float64]:
    """Pressure map (rows, cols) of Gaussian patches on the cylinder (rows wrap)."""
    i = np.arange(rows, dtype=np.float64)[:, None]
    j = np.arange(cols, dtype=np.float64)[None, :]
    out = np.zeros((rows, cols))
    for p in patches:
        d = (i - (p.row + rotation)) % rows
        d = np.minimum(d, rows - d)  # shortest way around the circumference
        out += p.force * np.exp(-0.5 * (d / p.sigma_row) ** 2 - 0.5 * ((j - p.col) / p.sigma_col) ** 2)
    return out


def smoothstep(u: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """0 below 0, 1 above 1, ``3u^2 - 2u^3`` between: a smooth onset ramp."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def as_generator(seed: int | np.random.Generator | None) -> np.random.Generator:
    """``seed`` itself when it is a Generator, else a new one seeded with it."""
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
