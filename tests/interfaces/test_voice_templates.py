"""The participant's templates: noise-masked spectra compared by dynamic time warping."""

from __future__ import annotations

import numpy as np
import pytest
from voice_signals import pcm, tone_burst

from interfaces.types import Intent
from interfaces.voice.templates import dtw_distance, spectrum, template_distances


def _literal_dtw(a: np.ndarray, b: np.ndarray) -> float:
    n, m = len(a), len(b)
    total = np.full((n + 1, m + 1), np.inf)
    total[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            step = float(np.linalg.norm(a[i - 1] - b[j - 1]))
            total[i, j] = step + min(total[i - 1, j], total[i, j - 1], total[i - 1, j - 1])
    return total[n, m] / (n + m)


@pytest.mark.parametrize(("n", "m"), [(1, 1), (2, 9), (17, 5), (30, 31)])
def test_dtw_matches_the_recurrence(n: int, m: int) -> None:
    rng = np.random.default_rng(n * 100 + m)
    a, b = rng.standard_normal((n, 4)), rng.standard_normal((m, 4))
    assert dtw_distance(a, b) == pytest.approx(_literal_dtw(a, b), rel=1e-12)
    assert dtw_distance(a, a) == 0.0


def test_templates_match_the_same_sound_whatever_its_level_and_floor() -> None:
    rng = np.random.default_rng(2)
    takes = {Intent.TURN_LEFT: [spectrum(pcm(tone_burst((300.0, 900.0, 2000.0), -6.0)))],
             Intent.SPEED_UP: [spectrum(pcm(tone_burst((2500.0, 600.0, 400.0), -6.0)))]}
    zeros = tone_burst((300.0, 900.0, 2000.0), -20.0)
    noisy = zeros + rng.standard_normal(len(zeros)) * 32767 * 10 ** (-60 / 20)
    for x in (zeros, noisy):
        d = template_distances(spectrum(pcm(x)), takes)
        assert d[Intent.TURN_LEFT] < 0.25 * d[Intent.SPEED_UP]


def test_silent_or_short_audio_has_no_spectrum() -> None:
    with pytest.raises(ValueError, match="digital silence"):
        spectrum(pcm(np.zeros(8000)))
    with pytest.raises(ValueError, match=r"audio of 500 samples: expected at least 1200"):
        spectrum(pcm(np.ones(500)))
