"""Reading utterances, and conditioning them so the recogniser does not depend on level or noise floor.

pocketsphinx's acoustic model was trained on recordings with a noise floor. A
take padded with *digital silence* (exact zeros: a sound card with a noise
gate, a headset with noise suppression) gives it silence frames far below
anything it knows, and its batch cepstral mean and noise estimate go wrong: on
the development set, with no threshold at all, the grammar pass heard 40 of
128 such takes as said, against 121 of 128 of the same commands with a noise
floor (docs/joystick-voice.md). Its own ``dither`` option brought that to 86;
this conditioning to 123.

:func:`condition_pcm` therefore brings every utterance to one level (its
loudest 10 ms frame at :data:`LEVEL_DBFS` RMS) and tops its noise floor up to
:data:`FLOOR_BELOW_LEVEL_DB` below that frame with a fixed, seeded white noise,
where the recording's own floor is lower. A take at -20 or at -3 dBFS peak
gives the same samples (up to rounding), and a take padded with zeros the same
kind of floor as one recorded in a quiet room. Both constants were chosen on
the development set.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["FLOOR_BELOW_LEVEL_DB", "LEVEL_DBFS", "SAMPLE_RATE_HZ", "condition_pcm", "read_wav_pcm16"]

SAMPLE_RATE_HZ = 16000
#: The loudest 10 ms frame of every utterance is brought to this RMS level, dBFS.
LEVEL_DBFS = -15.0
#: The noise floor is topped up to this far below the loudest frame, dB.
FLOOR_BELOW_LEVEL_DB = 40.0
_FRAME = 160  # 10 ms
_FLOOR_QUANTILE = 10  # the recording's own floor: this percentile of its frames' RMS
_FULL_SCALE = 32767.0
_SEED = 0


def read_wav_pcm16(path: str | os.PathLike[str]) -> bytes:
    """Read a WAV (or AIFF/FLAC) file as 16 kHz mono 16-bit PCM via SpeechRecognition.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If it is not a readable audio file.
    """
    import speech_recognition as sr

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"audio file {str(p)!r} not found")
    try:
        with sr.AudioFile(str(p)) as source:
            audio = sr.Recognizer().record(source)
    except (ValueError, EOFError) as exc:
        raise ValueError(f"{str(p)!r} is not a PCM WAV, AIFF or FLAC audio file: {exc}") from exc
    pcm: bytes = audio.get_raw_data(convert_rate=SAMPLE_RATE_HZ, convert_width=2)
    return pcm


def condition_pcm(pcm: bytes) -> bytes:
    """One utterance at the recogniser's level and with at least its noise floor.

    Parameters
    ----------
    pcm : bytes
        16 kHz mono 16-bit little-endian PCM.

    Returns
    -------
    bytes
        The same format and length. Digital silence throughout (nothing to
        scale) is returned unchanged; so is audio shorter than one 10 ms frame.
    """
    x = np.frombuffer(pcm, dtype="<i2").astype(np.float64)
    n = len(x) // _FRAME * _FRAME
    if n == 0:
        return pcm
    frame_rms = np.sqrt(np.mean(x[:n].reshape(-1, _FRAME) ** 2, axis=1))
    loudest = float(frame_rms.max())
    if loudest == 0.0:
        return pcm
    gain = _FULL_SCALE * 10 ** (LEVEL_DBFS / 20) / loudest
    own_floor = float(np.percentile(frame_rms, _FLOOR_QUANTILE)) * gain
    wanted = _FULL_SCALE * 10 ** ((LEVEL_DBFS - FLOOR_BELOW_LEVEL_DB) / 20)
    y = x * gain
    if own_floor < wanted:
        y += np.random.default_rng(_SEED).standard_normal(len(y)) * np.sqrt(wanted**2 - own_floor**2)
    return np.clip(np.round(y), -32768, 32767).astype("<i2").tobytes()
