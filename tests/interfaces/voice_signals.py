"""Synthetic signals for the voice tests: 16 kHz mono 16-bit PCM."""

from __future__ import annotations

import numpy as np

RATE = 16000


def pcm(x: np.ndarray) -> bytes:
    """Samples (full scale 32767) as 16-bit little-endian PCM, rounded and clipped."""
    return np.clip(np.round(x), -32768, 32767).astype("<i2").tobytes()


def samples(data: bytes) -> np.ndarray:
    """16-bit PCM as float samples."""
    return np.frombuffer(data, dtype="<i2").astype(np.float64)


def tone_burst(freqs: tuple[float, ...], peak_dbfs: float, pad_s: float = 0.4) -> np.ndarray:
    """A 0.5 s burst of tones (one after another) peaking at ``peak_dbfs``, padded with exact zeros."""
    parts = [np.sin(2 * np.pi * f * np.arange(int(RATE * 0.5 / len(freqs))) / RATE) for f in freqs]
    burst = np.concatenate(parts) * np.hanning(sum(map(len, parts)))
    pad = np.zeros(int(RATE * pad_s))
    return np.concatenate([pad, burst / np.abs(burst).max() * 32767 * 10 ** (peak_dbfs / 20), pad])
