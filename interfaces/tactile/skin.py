"""The simulated tactile skin: raw windows and frame streams for tests and the demo.

Two generators share one parameter record, :class:`SkinParams` (frozen, so an
evaluation can report it with :func:`dataclasses.asdict`):

* :func:`paper_dataset` -- the paper's simulated dataset (Section IV-B): five
  distinct base patterns, one per intent, each window rotated around the
  cylinder by a random whole number of rows and overlaid with Gaussian noise.
  The pattern's pressure varies in time as a press does: it ramps up from rest
  at a random onset and then fluctuates slowly (grip force is never constant).
* :class:`GripModel` -- a per-participant grip for a realistic stand-in for
  real data. A hand wraps the handle: a palm patch, four fingers around the far
  side, a thumb on the near side. Each intent changes where and how hard the
  hand presses (push = heel of the palm, pull = finger hook, twist = a couple
  of patches at opposite ends of the handle). Physics included: the
  participant's own grip angle and pattern placement; constant palm contact in
  every touching state (why ``speed_up`` is confused with ``neutral``); a
  trial-to-trial rotation of the whole grip (continuous, sub-row); per-trial
  force scaling; onset jitter with a finite rise time; crosstalk along the
  row and column stripes of the resistive grid; per-frame sensor noise; a
  reading floor at zero.

Geometry: 11 rows around the circumference (rows wrap; one row is
pi * 74 mm / 11 = 21 mm of arc) and 5 columns along the 150 mm axis.
A frame is an ``(rows, cols)`` float array of tared pressure (1.0 = a firm
press on one taxel). ``intent=None`` means the hand is off the handle.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from interfaces.types import INTENT_LABELS, Intent, TactileFrame

__all__ = [
    "DEFAULT_SKIN",
    "GripModel",
    "Hold",
    "SimulatedSkin",
    "SkinParams",
    "grip_dataset",
    "paper_base_patterns",
    "paper_dataset",
    "paper_envelope",
    "participant_grip",
    "total_pressure",
]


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
        pull or twist is), log-normal sigma.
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


# ---------------------------------------------------------------------------
# Rendering helpers

@dataclass(frozen=True, slots=True)
class _Patch:
    """A Gaussian contact patch: centre (row, col), force, spread (rows, cols)."""

    row: float
    col: float
    force: float
    sigma_row: float = 0.9
    sigma_col: float = 0.8


def _render(patches: Iterable[_Patch], rows: int, cols: int, rotation: float = 0.0) -> NDArray[np.float64]:
    """Pressure map (rows, cols) of Gaussian patches on the cylinder (rows wrap)."""
    i = np.arange(rows, dtype=np.float64)[:, None]
    j = np.arange(cols, dtype=np.float64)[None, :]
    out = np.zeros((rows, cols))
    for p in patches:
        d = (i - (p.row + rotation)) % rows
        d = np.minimum(d, rows - d)  # shortest way around the circumference
        out += p.force * np.exp(-0.5 * (d / p.sigma_row) ** 2 - 0.5 * ((j - p.col) / p.sigma_col) ** 2)
    return out


def _smoothstep(u: NDArray[np.float64] | float) -> NDArray[np.float64]:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


# ---------------------------------------------------------------------------
# The paper's simulated dataset

#: Base patterns of the paper-style set, as patches on an 11 x 5 skin (rows, cols, force).
_PAPER_PATTERNS: dict[Intent, tuple[_Patch, ...]] = {
    Intent.TURN_LEFT: (_Patch(3, 0, 1.0), _Patch(5, 2, 0.7), _Patch(7, 4, 0.4)),
    Intent.TURN_RIGHT: (_Patch(3, 4, 1.0), _Patch(5, 2, 0.7), _Patch(7, 0, 0.4)),
    Intent.SPEED_UP: (_Patch(5, 2, 1.0, 1.2, 1.5),),
    Intent.STOP: (_Patch(2, 2, 0.8, 0.8, 1.5), _Patch(8, 2, 0.8, 0.8, 1.5)),
    Intent.NEUTRAL: (_Patch(5, 1, 0.45, 1.0, 0.8), _Patch(5, 3, 0.45, 1.0, 0.8)),
}


def paper_base_patterns(params: SkinParams = DEFAULT_SKIN) -> NDArray[np.float64]:
    """The five base patterns of the paper-style set, shape (5, rows, cols), by label."""
    return np.stack([_render(_PAPER_PATTERNS[i], params.rows, params.cols) for i in INTENT_LABELS])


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
    ramp = np.where(rise > 0.0, _smoothstep((t - onset) / np.where(rise > 0.0, rise, 1.0)), t >= onset)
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
    rng = _rng(seed)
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

#: The canonical hand, relative to the grip row (0) on an 11 x 5 skin: palm on
#: top, fingers wrapping round the far side (+rows), thumb on the near side; each
#: intent adds its own patches to that constant hold.
def _canonical_hand(params: SkinParams) -> dict[Intent, tuple[_Patch, ...]]:
    """Patches per intent; the first three (palm, fingers, thumb) are the constant hold."""
    hold = (
        _Patch(0.0, 2.0, params.palm_pressure, 1.0, 1.1),  # palm on top
        _Patch(3.5, 2.0, params.finger_pressure, 0.9, 1.2),  # fingers round the far side
        _Patch(-2.5, 1.0, params.thumb_pressure, 0.7, 0.7),  # thumb on the near side
    )
    extra = params.intent_pressure
    return {
        Intent.NEUTRAL: hold,
        Intent.SPEED_UP: (*hold, _Patch(-0.7, 2.0, extra, 0.8, 1.0)),  # push: heel of the palm
        Intent.STOP: (*hold, _Patch(3.8, 2.0, extra, 0.8, 1.3)),  # pull: fingers hook
        Intent.TURN_LEFT: (*hold, _Patch(-1.0, 0.4, extra, 0.8, 0.7), _Patch(4.3, 3.6, extra, 0.8, 0.7)),
        Intent.TURN_RIGHT: (*hold, _Patch(-1.0, 3.6, extra, 0.8, 0.7), _Patch(4.3, 0.4, extra, 0.8, 0.7)),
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
    patches : dict of Intent to tuple of _Patch
        The participant's contact patches per intent (rows relative to
        ``grip_row``).
    """

    params: SkinParams
    grip_row: float
    patches: dict[Intent, tuple[_Patch, ...]] = field(repr=False)

    @classmethod
    def for_participant(
        cls, seed: int | np.random.Generator | None = None, params: SkinParams = DEFAULT_SKIN
    ) -> GripModel:
        """Draw a participant: grip angle uniform round the handle, own patch placement and forces."""
        rng = _rng(seed)
        p = params
        grip_row = float(rng.uniform(0.0, p.rows))
        hand = _canonical_hand(p)
        n_hold = _N_HOLD

        def own(patch: _Patch) -> _Patch:
            return _Patch(
                patch.row + rng.normal(0.0, p.participant_jitter_rows),
                float(np.clip(patch.col + rng.normal(0.0, p.participant_jitter_cols), 0.0, p.cols - 1.0)),
                patch.force * float(np.exp(rng.normal(0.0, p.participant_force_log_std))),
                patch.sigma_row,
                patch.sigma_col,
            )

        hold = tuple(own(patch) for patch in hand[Intent.NEUTRAL][:n_hold])  # the same hand in every intent
        patches = {intent: hold + tuple(own(patch) for patch in hand[intent][n_hold:]) for intent in INTENT_LABELS}
        return cls(params=p, grip_row=grip_row, patches=patches)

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
            return _render(patches, p.rows, p.cols, self.grip_row)
        placed = []
        for k, patch in enumerate(patches):
            jr, jc, jf = hold.jitter[k]
            log_sd = p.trial_patch_force_log_std if k < _N_HOLD else p.trial_intent_force_log_std
            placed.append(_Patch(
                patch.row + jr * p.trial_patch_jitter_rows,
                patch.col + jc * p.trial_patch_jitter_cols,
                patch.force * float(np.exp(jf * log_sd)),
                patch.sigma_row,
                patch.sigma_col,
            ))
        return hold.force * _render(placed, p.rows, p.cols, self.grip_row + hold.rotation)

    def sense(self, pressure: ArrayLike, rng: np.random.Generator) -> NDArray[np.float64]:
        """What the sensor reads for a contact pressure (..., rows, cols): tremor, crosstalk, noise, floor at 0."""
        p = self.params
        x = np.asarray(pressure, dtype=np.float64)
        x = x * (1.0 + rng.normal(0.0, p.tremor_std, size=x.shape[:-2] + (1, 1)))
        ghost = p.crosstalk * (x.mean(axis=-1, keepdims=True) + x.mean(axis=-2, keepdims=True))
        x = x + ghost + rng.normal(0.0, p.noise_std, size=x.shape)
        return np.maximum(x, 0.0)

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
        ramp = float(_smoothstep(since_onset_s / self.params.rise_time_s))
        a = self.pressure_map(previous, hold)
        b = self.pressure_map(intent, hold)
        return self.sense(a + ramp * (b - a), rng)

    def window(self, intent: Intent, rng: np.random.Generator) -> NDArray[np.float64]:
        """One calibration window (window_frames, rows, cols) of ``intent``, from a neutral hold."""
        p = self.params
        hold = self.draw_hold(rng)
        onset = rng.uniform(-p.onset_jitter_s, p.onset_jitter_s)
        t = np.arange(p.window_frames) / p.rate_hz
        ramp = _smoothstep((t - onset) / p.rise_time_s)[:, None, None]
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
        rng = _rng(seed)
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
        rng = _rng(seed)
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
                ramp = float(_smoothstep((t - onset) / p.rise_time_s))
                prev_map = prev_map + ramp * (cur_map - prev_map)  # where the hand is now
                if current is None and intent is not None:
                    hold = self.draw_hold(rng)
                current = None if intent is None else Intent(intent)
                cur_map = self.pressure_map(current, hold)
                onset = start
                k += 1
            ramp = float(_smoothstep((t - onset) / p.rise_time_s))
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
