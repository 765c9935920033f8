"""Offline recognition of the four voice commands, with out-of-grammar rejection.

A closed grammar maps any speech to *some* command, and a false "speed up"
moves a person. So each utterance is decoded twice by pocketsphinx (the US
English model bundled with the ``pocketsphinx`` wheel):

1. with the grammar ``commands.jsgf`` (``turn left | turn right | speed up |
   stop``), giving the best command and its path score;
2. with a free phone loop (``allphone`` search, the bundled phone language
   model), giving the best score any sequence of English phones reaches.

The confidence is the grammar path's score minus the phone loop's, per speech
frame (10 ms; silence excluded), in pocketsphinx's integer log units. Speech
that is one of the commands mostly scores close to the phone loop (about -30
.. +30); most other speech scores far below it, but phrases that sound like a
command ("sit up", "speak up") can score as high. Senone scores are computed for every senone
(``compallsen``), so both passes share one per-frame normalisation and their
scores are comparable. An utterance is accepted only above a threshold,
separately for moving commands and for ``stop`` (a false ``stop`` is safe, a
missed one is not, so ``stop`` is accepted more readily).

A moving command must also beat every *other* command: the grammar pass's
n-best list gives each command's best path score, and the winner's lead over
the runner-up, per speech frame, must reach ``min_margin_move``. This rejects
utterances the grammar cannot tell apart, such as a "turn left" whose "left"
scores almost as well as "right" (a turn the wrong way) and out-of-grammar
phrases that share only "turn" with two commands. A command with no rival in
the n-best list has an infinite margin.

The decoder is used directly rather than through SpeechRecognition's
``recognize_sphinx(grammar=...)``, which writes a ``.fsg`` next to the grammar
and fails on its second call when that file is left over.
"""

from __future__ import annotations

import logging
import math
import os
import re
import threading
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from interfaces.errors import RecognizerError
from interfaces.types import Intent

if TYPE_CHECKING:
    from interfaces.voice.enrolment import VoiceEnrolment

__all__ = [
    "COMMAND_PHRASES",
    "DEFAULT_MIN_CONFIDENCE_MOVE",
    "DEFAULT_MIN_CONFIDENCE_STOP",
    "DEFAULT_MIN_MARGIN_MOVE",
    "Recognition",
    "SphinxCommandRecognizer",
    "parse_command",
    "read_wav_pcm16",
]

log = logging.getLogger(__name__)

COMMAND_PHRASES: dict[str, Intent] = {
    "turn left": Intent.TURN_LEFT,
    "turn right": Intent.TURN_RIGHT,
    "speed up": Intent.SPEED_UP,
    "stop": Intent.STOP,
}
#: Chosen on a development set of other voices and phrases (make_fixtures.sh --dev):
#: the strictest thresholds that keep >= 95 % of its commands.
DEFAULT_MIN_CONFIDENCE_MOVE = -30.0
DEFAULT_MIN_CONFIDENCE_STOP = -40.0
#: Chosen on the same development set: the least lead over the runner-up command
#: (per speech frame) that halves its turn-left/turn-right confusions.
DEFAULT_MIN_MARGIN_MOVE = 1.0
_NBEST = 20  # n-best entries read for the runner-up command
SAMPLE_RATE_HZ = 16000
_FRAME_S = 0.01
_MAX_SPEECH_S = 3.0  # a command is short; longer speech is not one
_UNDERFLOW = -7_000_000  # log-domain scores at or below this have underflowed
# Wider than pocketsphinx's defaults (1e-48, 7e-29, 1e-48): with those, the
# grammar pass pruned the right path of some accents' "turn left" and fell
# back to "stop". A four-phrase grammar keeps wide beams cheap.
_BEAMS = {"beam": 1e-80, "wbeam": 1e-60, "pbeam": 1e-80}


def parse_command(text: str | None) -> Intent | None:
    """The command a transcript states, or None.

    Case, punctuation and extra spaces are ignored; anything but exactly one of
    the four phrases (``"turn left"``, ``"turn right"``, ``"speed up"``,
    ``"stop"``) is no command.
    """
    if not text:
        return None
    words = re.sub(r"[^a-z ]+", " ", text.lower()).split()
    return COMMAND_PHRASES.get(" ".join(words))


@dataclass(frozen=True, slots=True)
class Recognition:
    """One utterance's recognition result.

    Attributes
    ----------
    text : str
        The grammar pass's hypothesis ('' when it found none).
    command : Intent or None
        The accepted command, or None when rejected.
    confidence : float
        Score margin per speech frame against the free phone loop (-inf when
        the grammar found nothing); None for engines that give none.
    phones : str
        The phone loop's transcript (for the log; '' for other engines).
    latency_s : float
        Wall time spent recognising, s.
    margin : float or None
        Lead of the grammar's best command over the runner-up command, per
        speech frame (inf when no other command is in the n-best list); None
        for engines that give none.
    """

    text: str
    command: Intent | None
    confidence: float | None
    phones: str = ""
    latency_s: float = 0.0
    margin: float | None = None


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
    return audio.get_raw_data(convert_rate=SAMPLE_RATE_HZ, convert_width=2)


class SphinxCommandRecognizer:
    """pocketsphinx grammar decode + phone-loop rejection (offline).

    Parameters
    ----------
    min_confidence_move : float
        Least confidence to accept ``turn_left``, ``turn_right``, ``speed_up``.
    min_confidence_stop : float
        Least confidence to accept ``stop``.
    min_margin_move : float
        Least lead over the runner-up command (per speech frame) to accept
        ``turn_left``, ``turn_right``, ``speed_up``.
    enrolment : VoiceEnrolment or None
        A participant's fitted thresholds (:mod:`interfaces.voice.enrolment`):
        its ``min_confidence_move`` replaces the one given, and a command in
        its ``confused`` set needs a margin of at least
        :data:`~interfaces.voice.enrolment.CONFUSED_MIN_MARGIN`.
    model_dir : path or None
        A pocketsphinx model folder with ``en-us/`` (acoustic model),
        ``cmudict-en-us.dict`` and ``en-us-phone.lm.bin``; default the one in
        the pocketsphinx wheel.

    Notes
    -----
    Thread-safe (one decoder, behind a lock). Loading takes about 0.3 s.
    """

    def __init__(
        self,
        *,
        min_confidence_move: float = DEFAULT_MIN_CONFIDENCE_MOVE,
        min_confidence_stop: float = DEFAULT_MIN_CONFIDENCE_STOP,
        min_margin_move: float = DEFAULT_MIN_MARGIN_MOVE,
        enrolment: VoiceEnrolment | None = None,
        model_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        for name, value in (("min_confidence_move", min_confidence_move), ("min_confidence_stop", min_confidence_stop),
                            ("min_margin_move", min_margin_move)):
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"{name} = {value!r}: expected a finite number")
        self.min_confidence_move = float(min_confidence_move)
        self.min_confidence_stop = float(min_confidence_stop)
        self.min_margin_move = float(min_margin_move)
        self.enrolment: VoiceEnrolment | None = None
        self._lock = threading.Lock()
        self._decoder = self._make_decoder(model_dir)
        self._logmath = self._decoder.get_logmath()
        if enrolment is not None:
            self.apply_enrolment(enrolment)

    def apply_enrolment(self, enrolment: VoiceEnrolment) -> None:
        """Use a participant's fitted thresholds from now on (see the class's ``enrolment``)."""
        with self._lock:
            self.enrolment = enrolment
            self.min_confidence_move = enrolment.min_confidence_move

    def min_margin_for(self, command: Intent | None) -> float:
        """Least margin (per speech frame) a moving command needs: larger for one the enrolment found confusable."""
        if self.enrolment is None or command not in self.enrolment.confused:
            return self.min_margin_move
        from interfaces.voice import enrolment  # imports this module: not at the top

        return max(self.min_margin_move, enrolment.CONFUSED_MIN_MARGIN)

    @staticmethod
    def _make_decoder(model_dir: str | os.PathLike[str] | None) -> Any:
        try:
            from pocketsphinx import Decoder, get_model_path
        except ImportError as exc:
            raise RecognizerError("the offline recogniser needs pocketsphinx (pip install pocketsphinx)") from exc
        root = Path(model_dir) if model_dir is not None else Path(get_model_path()) / "en-us"
        paths = {"hmm": root / "en-us", "dict": root / "cmudict-en-us.dict", "phones": root / "en-us-phone.lm.bin"}
        for what, p in paths.items():
            if not p.exists():
                raise RecognizerError(f"pocketsphinx model file {str(p)!r} ({what}) is missing")
        grammar = resources.files("interfaces.voice").joinpath("commands.jsgf").read_text()
        try:
            decoder = Decoder(
                hmm=str(paths["hmm"]), dict=str(paths["dict"]), lm=None, logfn=os.devnull,
                compallsen=True, **_BEAMS,
            )
            decoder.add_jsgf_string("commands", grammar)
            decoder.add_allphone_file("phones", str(paths["phones"]))
        except RuntimeError as exc:
            raise RecognizerError(f"pocketsphinx could not load the model in {str(root)!r}: {exc}") from exc
        return decoder

    def _decode(self, search: str, pcm: bytes) -> tuple[str, int | None, list[Any]]:
        """Decode with one search: (hypothesis, path score in log units, word segments)."""
        d = self._decoder
        d.reinit_feat()  # fresh noise estimate: each utterance decodes the same whatever came before
        d.activate_search(search)
        d.start_utt()
        d.process_raw(pcm, False, True)
        d.end_utt()
        hyp = d.hyp()
        if hyp is None:
            return "", None, []
        return hyp.hypstr.strip(), int(self._logmath.log(hyp.score)), list(d.seg() or [])

    def _command_scores(self) -> dict[str, float]:
        """Best n-best path score of each complete command phrase, from the last grammar decode."""
        scores: dict[str, float] = {}
        for _, hyp in zip(range(_NBEST), self._decoder.nbest()):
            if hyp is None or hyp.score <= 0:  # the iterator can end on an empty entry
                break
            phrase = hyp.hypstr.strip()
            if phrase in COMMAND_PHRASES:
                scores[phrase] = max(scores.get(phrase, -math.inf), self._logmath.log(hyp.score))
        return scores

    def recognize_pcm(self, pcm: bytes) -> Recognition:
        """Recognise one utterance: 16 kHz mono 16-bit little-endian PCM."""
        t0 = time.perf_counter()
        with self._lock:
            text, g_score, segs = self._decode("commands", pcm)
            rivals = self._command_scores() if text in COMMAND_PHRASES else {}
            phones, p_score, _ = self._decode("phones", pcm)
        speech = sum(s.end_frame - s.start_frame + 1 for s in segs if not s.word.startswith(("<", "[", "+")))
        command = COMMAND_PHRASES.get(text)
        confidence = margin = -math.inf
        scored = command is not None and g_score is not None and p_score is not None and speech > 0
        if scored and g_score > _UNDERFLOW and p_score > _UNDERFLOW and speech * _FRAME_S <= _MAX_SPEECH_S:
            confidence = (g_score - p_score) / speech
            best = rivals.pop(text, g_score)
            margin = (best - max(rivals.values())) / speech if rivals else math.inf
        if command is Intent.STOP:
            accepted = command if confidence >= self.min_confidence_stop else None
        else:
            ok = confidence >= self.min_confidence_move and margin >= self.min_margin_for(command)
            accepted = command if ok else None
        result = Recognition(text, accepted, confidence, phones, time.perf_counter() - t0, margin)
        log.debug("heard %r (phones %r): confidence %.1f, margin %.1f -> %s",
                  text, phones, confidence, margin, accepted)
        return result

    def recognize_audio(self, audio: Any) -> Recognition:
        """Recognise a SpeechRecognition ``AudioData`` (any rate/width; converted)."""
        return self.recognize_pcm(audio.get_raw_data(convert_rate=SAMPLE_RATE_HZ, convert_width=2))

    def recognize_file(self, path: str | os.PathLike[str]) -> Recognition:
        """Recognise one audio file (see :func:`read_wav_pcm16` for the errors)."""
        return self.recognize_pcm(read_wav_pcm16(path))
