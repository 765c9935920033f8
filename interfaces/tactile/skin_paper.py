"""The paper's simulated tactile dataset (Section IV-B).

Five distinct base patterns, one per intent, each window rotated around the
cylinder by a random whole number of rows and overlaid with Gaussian noise.
The pattern's pressure varies in time as a press does: it ramps up from rest
at a random onset and then fluctuates slowly (grip force is never constant).
Parameters: :class:`~interfaces.tactile.skin_params.SkinParams` (``paper_*``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from interfaces.tactile.skin_params import DEFAULT_SKIN, Patch, SkinParams, as_generator, render, smoothstep
from interfaces.types import INTENT_LABELS, Intent

__all__ = ["paper_base_patterns", "paper_dataset", "paper_envelope"]


#: Base patterns of the paper-style set, as patches on an 11 x 5 skin (rows, cols, force).
_PAPER_PATTERNS: dict[Intent, tuple[Patch, ...]] = {
    Intent.TURN_LEFT: (Patch(3, 0, 1.0), Patch(5, 2, 0.7), Patch(7, 4, 0.4)),
    Intent.TURN_RIGHT: (Patch(3, 4, 1.0), Patch(5, 2, 0.7), Patch(7, 0, 0.4)),
    Intent.SPEED_UP: (Patch(5, 2, 1.0, 1.2, 1.5),),
    Intent.STOP: (Patch(2, 2, 0.8, 0.8, 1.5), Patch(8, 2, 0.8, 0.8, 1.5)),
    Intent.NEUTRAL: (Patch(5, 1, 0.45, 1.0, 0.8), Patch(5, 3, 0.45, 1.0, 0.8)),
}


def paper_base_patterns(params: SkinParams = DEFAULT_SKIN) -> NDArray[np.float64]:
    """The five base patterns of the paper-style set, shape (5, rows, cols), by label."""
    return np.stack([render(_PAPER_PATTERNS[i], params.rows, params.cols) for i in INTENT_LABELS])


def paper_envelope(
    n: int, rng: np.random.Generator, params: SkinParams = DEFAULT_SKIN
) -> NDArray[np.float64]:
    """Force envelopes of ``n`` paper-style presses, shape (n, window_frames), 1.0 = the base pattern.

    ``a(t) = ramp(t) * max(0, 1 + m(t))``: ``ramp`` is a smooth step from 0
    (no contact) to 1 that starts at ``t_0 ~ U[0, paper_onset_max_s]`` and
    lasts ``r ~ U[paper_rise_min_s, paper_rise_max_s]``; ``m`` is a stationary
    AR(1) process (white noise through a first-order low-pass with corner
    ``paper_force_fluct_hz``) of standard deviation ``paper_force_fluct_std``,
    drawn independently for every press. With ``paper_onset_max_s``, both
    rise times and ``paper_force_fluct_std`` set to 0 the envelope is 1 (a
    pattern constant over the window, the generator's earlier behaviour).
    """
    p = params
    t = np.arange(p.window_frames) / p.rate_hz
    onset = rng.uniform(0.0, p.paper_onset_max_s, size=(n, 1))
    rise = rng.uniform(p.paper_rise_min_s, p.paper_rise_max_s, size=(n, 1))
    ramp = np.where(rise > 0.0, smoothstep((t - onset) / np.where(rise > 0.0, rise, 1.0)), t >= onset)
    phi = math.exp(-2.0 * math.pi * p.paper_force_fluct_hz / p.rate_hz)
    innovations = rng.standard_normal((n, p.window_frames)) * p.paper_force_fluct_std
    m = np.empty((n, p.window_frames))
    m[:, 0] = innovations[:, 0]  # start from the stationary distribution
    for k in range(1, p.window_frames):
        m[:, k] = phi * m[:, k - 1] + math.sqrt(1.0 - phi * phi) * innovations[:, k]
    return ramp * np.maximum(0.0, 1.0 + m)


def paper_dataset(
    seed: int | np.random.Generator | None = None, params: SkinParams = DEFAULT_SKIN
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The paper's simulated dataset: base patterns, random rotational shifts, noise.

    Frame ``t`` of window ``w`` of intent ``c`` is
    ``a_w(t) * roll(P_c, s_w, rows) + E_w + N_{w,t}``: the rolled base pattern
    pressed with the force envelope ``a_w`` (:func:`paper_envelope`: onset
    ramp from rest, slow grip-force fluctuation), ``s_w`` uniform in
    ``-paper_max_shift_rows .. paper_max_shift_rows``, and two additive noise
    terms, a per-window deviation ``E_w ~ N(0, paper_trial_noise_std**2)``
    and per-frame noise ``N ~ N(0, paper_noise_std**2)``.

    Returns
    -------
    X : ndarray of shape (5 * n_per_intent, window_frames, rows, cols)
    y : ndarray of shape (5 * n_per_intent,), int labels 0..4, grouped by intent
    """
    rng = as_generator(seed)
    p = params
    base = paper_base_patterns(p)
    n = p.n_per_intent
    y = np.repeat(np.arange(len(INTENT_LABELS), dtype=np.int64), n)
    shifts = rng.integers(-p.paper_max_shift_rows, p.paper_max_shift_rows + 1, size=y.size)
    maps = np.stack([np.roll(base[c], s, axis=0) for c, s in zip(y, shifts, strict=True)])
    offsets = rng.normal(0.0, p.paper_trial_noise_std, size=maps.shape)
    noise = rng.normal(0.0, p.paper_noise_std, size=(y.size, p.window_frames, p.rows, p.cols))
    envelope = paper_envelope(y.size, rng, p)
    X = envelope[:, :, None, None] * maps[:, None] + offsets[:, None] + noise
    return X, y


# ---------------------------------------------------------------------------
# The per-participant grip model
