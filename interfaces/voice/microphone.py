"""How loud the microphone hears the room: for the preflight (``tacnav check --microphone``).

Opens the microphone the voice condition listens to (SpeechRecognition's
``Microphone``, PyAudio underneath), reads raw 16-bit samples for a moment and
reports their RMS level in dBFS (0 dBFS: a full-scale square wave; silence is
``-inf``).
"""

from __future__ import annotations

import math
import time
from typing import Any, NamedTuple

import numpy as np

from interfaces.errors import RecognizerError

__all__ = ["MicrophoneLevel", "microphone_level", "pcm16_dbfs"]


class MicrophoneLevel(NamedTuple):
    """The microphone's name and the room's level, dBFS."""

    name: str
    dbfs: float


def pcm16_dbfs(data: bytes) -> float:
    """RMS level of little-endian 16-bit PCM ``data`` in dBFS (``-inf`` for silence or no data)."""
    samples = np.frombuffer(data[: len(data) // 2 * 2], dtype="<i2").astype(np.float64)
    if samples.size == 0:
        return -math.inf
    rms = math.sqrt(float(np.mean(samples * samples))) / 32768.0
    return 20.0 * math.log10(rms) if rms > 0 else -math.inf


def microphone_level(config: Any, seconds: float = 0.5) -> MicrophoneLevel:
    """Open the microphone of ``config`` (a :class:`~interfaces.voice.VoiceConfig`) and measure the level.

    Raises
    ------
    RecognizerError
        If PyAudio or the input device is missing.
    """
    try:
        import speech_recognition as sr

        index = config.microphone_index
        names = sr.Microphone.list_microphone_names()
        name = names[index] if index is not None and index < len(names) else "default input"
        chunks = []
        with sr.Microphone(device_index=index, sample_rate=16000) as source:
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline:
                chunks.append(source.stream.read(source.CHUNK))
    except (AttributeError, OSError, ImportError) as exc:  # AttributeError: PyAudio missing
        raise RecognizerError(f"cannot open the microphone (needs PyAudio and an input device): {exc}") from exc
    return MicrophoneLevel(name, pcm16_dbfs(b"".join(chunks)))
