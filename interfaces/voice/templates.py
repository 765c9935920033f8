"""The participant's own enrolment takes as templates: noise-masked cepstra compared by dynamic time warping.

pocketsphinx's acoustic model knows no particular speaker: for some accents it
hears "turn left" as "turn right" however often they say it. The enrolment
takes are this speaker's own commands, so an utterance can also be compared
with them. Each take is kept as its mel power spectrum (26 bands, 130-6800 Hz,
10 ms frames), scaled so that its loudest frame has unit power, together with
its *floor*: the noise in its quietest frames, and never less than
:data:`RELATIVE_FLOOR_DB` below the loudest frame. Two spectra are compared
with the higher of their two floors added to both (noise masking), so that a
take padded with digital silence, one with a noise floor, and one at another
level give the same cepstra where the speech is above both floors. The
cepstra (coefficients 1-12 of the log mel spectrum, mean removed, with their
time derivatives) are aligned by dynamic time warping; the distance is the
mean Euclidean step along the best path (per frame of the two sequences).

Only numpy and scipy; no audio library.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from interfaces.types import Intent

__all__ = ["RELATIVE_FLOOR_DB", "Spectrum", "dtw_distance", "spectrum", "template_distances"]

SAMPLE_RATE_HZ = 16000
_FRAME, _HOP, _NFFT = 400, 160, 512  # 25 ms Hamming window, 10 ms hop
_N_BANDS, _N_CEPS = 26, 12
_LOW_HZ, _HIGH_HZ = 130.0, 6800.0  # the acoustic model's band (its feat.params)
#: A take's floor is at least this far below its loudest frame, dB.
RELATIVE_FLOOR_DB = 40.0
#: Frames within this of the loudest (and well above the floor) are the speech that is compared, dB.
_SPEECH_RANGE_DB = 30.0
_QUIET_FRACTION = 0.2  # the quietest frames that estimate the noise
_RESOLUTION_DB = 0.01  # spectra are kept (and written to enrolment files) at this resolution
_POWER_FLOOR = 1e-12  # digital silence, as power; far below any floor


def _mel_filterbank() -> np.ndarray:
    """(26, 257) triangular filters, equally spaced on the mel scale."""
    def mel(f: np.ndarray) -> np.ndarray:
        return 2595.0 * np.log10(1.0 + f / 700.0)

    edges_mel = np.linspace(mel(np.array(_LOW_HZ)), mel(np.array(_HIGH_HZ)), _N_BANDS + 2)
    edges = np.floor((_NFFT + 1) * 700.0 * (10 ** (edges_mel / 2595.0) - 1.0) / SAMPLE_RATE_HZ).astype(int)
    bank = np.zeros((_N_BANDS, _NFFT // 2 + 1))
    for b in range(_N_BANDS):
        lo, mid, hi = edges[b], edges[b + 1], edges[b + 2]
        bank[b, lo:mid] = (np.arange(lo, mid) - lo) / max(mid - lo, 1)
        bank[b, mid:hi] = (hi - np.arange(mid, hi)) / max(hi - mid, 1)
    return bank


_FILTERBANK = _mel_filterbank()


@dataclass(frozen=True, slots=True, eq=False)
class Spectrum:
    """One take's mel power spectrum and floor, at :data:`_RESOLUTION_DB` resolution.

    Attributes
    ----------
    power : ndarray, shape (n_frames, 26)
        Mel band power per 10 ms frame, the loudest frame's total scaled to 1.
    floor : ndarray, shape (26,)
        The take's noise floor per band, on the same scale.
    """

    power: np.ndarray
    floor: np.ndarray

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Spectrum) and np.array_equal(self.power, other.power) \
            and np.array_equal(self.floor, other.floor)

    __hash__ = None  # type: ignore[assignment]  # mutable arrays: not hashable

    def to_db(self) -> tuple[np.ndarray, np.ndarray]:
        """(power, floor) in dB, as written to a file; :meth:`from_db` gives back an equal spectrum."""
        return _db(self.power), _db(self.floor)

    @classmethod
    def from_db(cls, power_db: np.ndarray, floor_db: np.ndarray) -> Spectrum:
        """The spectrum of :meth:`to_db`'s output."""
        return cls(10 ** (np.round(power_db, 2) / 10), 10 ** (np.round(floor_db, 2) / 10))


def _db(power: np.ndarray) -> np.ndarray:
    db: np.ndarray = np.round(10 * np.log10(np.maximum(power, _POWER_FLOOR)) / _RESOLUTION_DB) * _RESOLUTION_DB
    return db


def spectrum(pcm: bytes) -> Spectrum:
    """The mel spectrum and floor of 16 kHz mono 16-bit PCM.

    Raises
    ------
    ValueError
        If the audio is shorter than 6 frames (about 75 ms) or silent.
    """
    x = np.frombuffer(pcm, dtype="<i2").astype(np.float64)
    n_frames = 1 + (len(x) - _FRAME) // _HOP if len(x) >= _FRAME else 0
    if n_frames < 6:
        raise ValueError(f"audio of {len(x)} samples: expected at least {_FRAME + 5 * _HOP} (75 ms)")
    x = np.append(x[0], x[1:] - 0.97 * x[:-1])  # pre-emphasis
    index = np.arange(_FRAME)[None, :] + _HOP * np.arange(n_frames)[:, None]
    power = (np.abs(np.fft.rfft(x[index] * np.hamming(_FRAME), _NFFT)) ** 2) @ _FILTERBANK.T
    loudest = power.sum(axis=1).max()
    if loudest <= 0:
        raise ValueError("the audio is digital silence: no speech to compare")
    power /= loudest
    energy = power.sum(axis=1)
    noise = power[energy <= np.quantile(energy, _QUIET_FRACTION)].mean(axis=0)
    floor = np.maximum(10 ** (-RELATIVE_FLOOR_DB / 10) / _N_BANDS, 3.0 * noise)
    return Spectrum.from_db(_db(power), _db(floor))


def _cepstra(power: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """(n, 24) cepstra 1-12 with their derivatives, of the speech frames of a floored spectrum."""
    from scipy.fft import dct

    floored = power + floor
    energy = floored.sum(axis=1)
    speech = np.flatnonzero(energy > max(energy.max() * 10 ** (-_SPEECH_RANGE_DB / 10), 2.0 * floor.sum()))
    if len(speech) < 5:
        speech = np.arange(len(energy))
    ceps = dct(np.log(floored[speech[0]:speech[-1] + 1]), type=2, axis=1, norm="ortho")[:, 1:_N_CEPS + 1]
    ceps -= ceps.mean(axis=0)
    return np.hstack([ceps, np.gradient(ceps, axis=0)])


def dtw_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Mean Euclidean step of the best monotonic alignment of two (n, d) and (m, d) sequences.

    The cumulative cost D[i, j] = c[i, j] + min(D[i-1, j], D[i, j-1], D[i-1, j-1]), with
    c[i, j] = |a_i - b_j|; returns D[n, m] / (n + m). One row at a time: with
    v[j] = min(D[i-1, j], D[i-1, j-1]) and S the running sum of the row's c,
    D[i, j] = S[j] + min over k <= j of (v[k] - S[k-1]).
    """
    step = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1))
    previous = np.concatenate([[0.0], np.full(len(b), np.inf)])  # row 0 of D, columns 0..m
    for row in step:
        v = np.minimum(previous[1:], previous[:-1])
        running = np.cumsum(row)
        current = running + np.minimum.accumulate(v - (running - row))
        previous = np.concatenate([[np.inf], current])
    return float(previous[-1] / (len(a) + len(b)))


def pair_distance(a: Spectrum, b: Spectrum) -> float:
    """DTW distance between two takes, both masked by the higher of their floors."""
    floor = np.maximum(a.floor, b.floor)
    return dtw_distance(_cepstra(a.power, floor), _cepstra(b.power, floor))


def template_distances(utterance: Spectrum, templates: Mapping[Intent, Sequence[Spectrum]]) -> dict[Intent, float]:
    """Each command's nearest template distance to the utterance."""
    return {command: min(pair_distance(utterance, t) for t in takes) for command, takes in templates.items() if takes}
