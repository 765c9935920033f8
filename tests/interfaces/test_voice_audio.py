"""Conditioning utterances: the level and noise floor the recogniser sees."""

from __future__ import annotations

import numpy as np
import pytest
from voice_signals import RATE, pcm, samples, tone_burst

from interfaces.voice import condition_pcm
from interfaces.voice.audio import FLOOR_BELOW_LEVEL_DB, LEVEL_DBFS


def _rms_dbfs(x: np.ndarray) -> float:
    return 20 * np.log10(np.sqrt(np.mean(x**2)) / 32767)


def test_level_does_not_change_the_conditioned_utterance() -> None:
    quiet, loud = (condition_pcm(pcm(tone_burst((300.0, 1200.0), p))) for p in (-20.0, -3.0))
    assert np.abs(samples(quiet) - samples(loud)).max() <= 3  # rounding of the two recordings only
    loudest_frame = np.sqrt(np.mean(samples(loud)[: len(samples(loud)) // 160 * 160].reshape(-1, 160) ** 2, 1)).max()
    assert 20 * np.log10(loudest_frame / 32767) == pytest.approx(LEVEL_DBFS, abs=0.01)


def test_digital_silence_gets_a_noise_floor_below_the_speech() -> None:
    x = samples(condition_pcm(pcm(tone_burst((500.0,), -12.0))))
    padding = x[: int(RATE * 0.35)]
    assert np.count_nonzero(padding) > 0.9 * len(padding)
    assert _rms_dbfs(padding) == pytest.approx(LEVEL_DBFS - FLOOR_BELOW_LEVEL_DB, abs=0.5)


def test_a_recording_with_its_own_floor_gets_no_more_noise() -> None:
    rng = np.random.default_rng(1)
    x = tone_burst((500.0,), -6.0) + rng.standard_normal(int(RATE * 1.3)) * 32767 * 10 ** (-40 / 20)
    conditioned = samples(condition_pcm(pcm(x)))
    gain = conditioned[:4000].std() / x[:4000].std()  # the padding is the recording's own noise, scaled
    assert np.corrcoef(conditioned[:4000], x[:4000])[0, 1] > 0.999
    assert 20 * np.log10(gain) < 12.0


@pytest.mark.parametrize("data", [b"", pcm(np.zeros(8000)), pcm(np.ones(100))])
def test_silence_or_too_short_is_left_alone(data: bytes) -> None:
    assert condition_pcm(data) == data
