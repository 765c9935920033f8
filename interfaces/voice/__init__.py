"""Voice control: offline command recognition with rejection, and the voice controller.

``interfaces.voice`` imports no audio library; SpeechRecognition and
pocketsphinx are imported when a recogniser is built or a file is read.
"""

from interfaces.voice.audio import condition_pcm
from interfaces.voice.controller import (
    ENGINES,
    OnlineRecognizer,
    VoiceConfig,
    VoiceController,
    microphone_capture,
    offline_recognizer,
)
from interfaces.voice.decision import Scores, TemplateMatch, Thresholds, decide
from interfaces.voice.enrolment import (
    EnrolmentSample,
    VoiceEnrolment,
    enrol_pcm,
    fit_enrolment,
    record_enrolment,
)
from interfaces.voice.fallback import FixedThresholdsUsed, enrol_with_retries, enrolment_from_dict
from interfaces.voice.microphone import MicrophoneLevel, microphone_level, pcm16_dbfs
from interfaces.voice.recognizer import (
    COMMAND_PHRASES,
    Recognition,
    SphinxCommandRecognizer,
    parse_command,
    read_wav_pcm16,
)

__all__ = [
    "COMMAND_PHRASES",
    "ENGINES",
    "EnrolmentSample",
    "FixedThresholdsUsed",
    "OnlineRecognizer",
    "Recognition",
    "Scores",
    "SphinxCommandRecognizer",
    "TemplateMatch",
    "Thresholds",
    "VoiceConfig",
    "VoiceController",
    "VoiceEnrolment",
    "condition_pcm",
    "decide",
    "enrol_pcm",
    "enrol_with_retries",
    "enrolment_from_dict",
    "fit_enrolment",
    "MicrophoneLevel",
    "microphone_capture",
    "microphone_level",
    "pcm16_dbfs",
    "offline_recognizer",
    "parse_command",
    "read_wav_pcm16",
    "record_enrolment",
]
