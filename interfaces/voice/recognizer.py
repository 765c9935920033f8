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

Every utterance is first conditioned (:func:`interfaces.voice.audio.condition_pcm`:
one level, and a noise floor where the recording has none), so digital
silence and the recording level do not change what is heard. The decision is
:func:`interfaces.voice.decision.decide`: the fixed thresholds, or with a
participant's enrolment their own threshold, confusable pairs and templates.
An enrolment may also carry the acoustic model's adaptation to the participant
(an MLLR transform, :mod:`interfaces.voice.adaptation`): the utterance is then
decoded with the adapted model first and, when that decision rejects it, with
the unadapted model by the same rule.

The decoder is used directly rather than through SpeechRecognition's
``recognize_sphinx(grammar=...)``, which writes a ``.fsg`` next to the grammar
and fails on its second call when that file is left over.
"""

from __future__ import annotations

import logging
import math
import os
import tempfile
import threading
import time
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from interfaces.errors import RecognizerError
from interfaces.types import Intent
from interfaces.voice.adaptation import AcousticModel, MllrTransform, estimate_mllr
from interfaces.voice.audio import SAMPLE_RATE_HZ, condition_pcm, read_wav_pcm16
from interfaces.voice.commands import COMMAND_PHRASES, Recognition, parse_command
from interfaces.voice.decision import Enrolled, Scores, Thresholds, decide, personal_threshold, required_margin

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

#: Chosen on the development set (make_sets.py dev), on conditioned audio: the most
#: commands with at most 1 in 8 out-of-grammar phrases accepted as a moving command.
DEFAULT_MIN_CONFIDENCE_MOVE = Thresholds().min_confidence_move
DEFAULT_MIN_CONFIDENCE_STOP = Thresholds().min_confidence_stop
DEFAULT_MIN_MARGIN_MOVE = Thresholds().min_margin_move
_NBEST = 20  # n-best entries read for the runner-up command
_FRAME_S = 0.01
_MAX_SPEECH_S = 3.0  # a command is short; longer speech is not one
_MAX_DECODERS = 4  # adapted decoders kept (each holds its own copy of the model)
_UNDERFLOW = -7_000_000  # log-domain scores at or below this have underflowed
# Wider than pocketsphinx's defaults (1e-48, 7e-29, 1e-48): with those, the
# grammar pass pruned the right path of some accents' "turn left" and fell
# back to "stop". A four-phrase grammar keeps wide beams cheap.
_BEAMS = {"beam": 1e-80, "wbeam": 1e-60, "pbeam": 1e-80}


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
    enrolment : Enrolled or None
        A participant's fitted settings (a
        :class:`~interfaces.voice.enrolment.VoiceEnrolment`);
        decisions then follow :func:`interfaces.voice.decision.decide`.
    model_dir : path or None
        A pocketsphinx model folder with ``en-us/`` (acoustic model),
        ``cmudict-en-us.dict`` and ``en-us-phone.lm.bin``; default the one in
        the pocketsphinx wheel.

    Notes
    -----
    Thread-safe (the decoders behind one lock). Loading takes about 0.3 s, and
    as long again the first time a participant's adapted model is used.
    """

    def __init__(
        self,
        *,
        min_confidence_move: float = DEFAULT_MIN_CONFIDENCE_MOVE,
        min_confidence_stop: float = DEFAULT_MIN_CONFIDENCE_STOP,
        min_margin_move: float = DEFAULT_MIN_MARGIN_MOVE,
        enrolment: Enrolled | None = None,
        model_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        self.fixed = Thresholds(min_confidence_move, min_confidence_stop, min_margin_move)
        self.enrolment: Enrolled | None = None
        self._lock = threading.Lock()
        self._paths = _model_paths(model_dir)
        self._decoders: dict[MllrTransform | None, Any] = {None: self._make_decoder(None)}
        if enrolment is not None:
            self.apply_enrolment(enrolment)

    def apply_enrolment(self, enrolment: Enrolled | None) -> None:
        """Use a participant's fitted settings from now on (None: the fixed thresholds again)."""
        with self._lock:
            self.enrolment = enrolment

    @property
    def min_confidence_move(self) -> float:
        """The moving-command threshold in use: the participant's (never stricter than fixed) or the fixed one."""
        enrolment = self.enrolment
        return self.fixed.min_confidence_move if enrolment is None else personal_threshold(self.fixed, enrolment)

    @property
    def min_confidence_stop(self) -> float:
        """The fixed ``stop`` threshold."""
        return self.fixed.min_confidence_stop

    @property
    def min_margin_move(self) -> float:
        """The fixed margin a moving command needs."""
        return self.fixed.min_margin_move

    def min_margin_for(self, command: Intent | None, runner_up: Intent | None = None) -> float:
        """Least margin (per speech frame) ``command`` needs over ``runner_up``: larger for a confusable pair."""
        return required_margin(self.fixed, self.enrolment, Scores(command, 0.0, 0.0, runner_up))

    def _make_decoder(self, transform: MllrTransform | None, **options: Any) -> Any:
        """A decoder of the model (means adapted by ``transform``), with the grammar and the phone loop."""
        from pocketsphinx import Decoder

        grammar = resources.files("interfaces.voice").joinpath("commands.jsgf").read_text()
        with tempfile.TemporaryDirectory(prefix="tacnav-voice-") as tmp:
            if transform is not None:  # pocketsphinx reads the transform from a file, when the decoder is made
                options["mllr"] = os.path.join(tmp, "mllr")
                Path(options["mllr"]).write_text(transform.to_text())
            try:
                decoder = Decoder(hmm=str(self._paths["hmm"]), dict=str(self._paths["dict"]), lm=None,
                                  logfn=os.devnull, compallsen=True, **_BEAMS, **options)
                decoder.add_jsgf_string("commands", grammar)
                decoder.add_allphone_file("phones", str(self._paths["phones"]))
            except RuntimeError as exc:
                raise RecognizerError(f"pocketsphinx could not load the model {str(self._paths['hmm'])!r}: "
                                      f"{exc}") from exc
        return decoder

    def _decoder(self, transform: MllrTransform | None) -> Any:
        """The decoder adapted by ``transform`` (made on first use; call with the lock held)."""
        if transform not in self._decoders:
            if len(self._decoders) > _MAX_DECODERS:  # one per participant of a bench: keep the unadapted one
                for key in [k for k in self._decoders if k is not None][:-1]:
                    del self._decoders[key]
            self._decoders[transform] = self._make_decoder(transform)
        return self._decoders[transform]

    def speaker_transform(self, takes: Sequence[tuple[Intent, bytes]]) -> MllrTransform | None:
        """An MLLR transform of the model to the speaker of these (prompted command, PCM) takes.

        See :mod:`interfaces.voice.adaptation`; None when no take aligns to its phrase.
        """
        from pocketsphinx import Decoder

        model = AcousticModel.load(self._paths["hmm"])

        def aligner(logdir: str, mllr: str | None) -> Any:
            extra = {} if mllr is None else {"mllr": mllr}
            return Decoder(hmm=str(self._paths["hmm"]), dict=str(self._paths["dict"]), lm=None, logfn=os.devnull,
                           mfclogdir=logdir, **_BEAMS, **extra)

        phrases = {intent: phrase for phrase, intent in COMMAND_PHRASES.items()}
        return estimate_mllr(model, aligner, [(condition_pcm(pcm), phrases[c]) for c, pcm in takes])

    @staticmethod
    def _decode(d: Any, search: str, pcm: bytes) -> tuple[str, int | None, list[Any]]:
        """Decode with one search: (hypothesis, path score in log units, word segments)."""
        d.reinit_feat()  # fresh noise estimate: each utterance decodes the same whatever came before
        d.activate_search(search)
        d.start_utt()
        d.process_raw(pcm, False, True)
        d.end_utt()
        hyp = d.hyp()
        if hyp is None:
            return "", None, []
        return hyp.hypstr.strip(), int(d.get_logmath().log(hyp.score)), list(d.seg() or [])

    @staticmethod
    def _command_scores(d: Any) -> dict[str, float]:
        """Best n-best path score of each complete command phrase, from the decoder's last grammar decode."""
        scores: dict[str, float] = {}
        logmath = d.get_logmath()
        for _, hyp in zip(range(_NBEST), d.nbest(), strict=False):
            if hyp is None or hyp.score <= 0:  # the iterator can end on an empty entry
                break
            phrase = hyp.hypstr.strip()
            if phrase in COMMAND_PHRASES:
                scores[phrase] = max(scores.get(phrase, -math.inf), logmath.log(hyp.score))
        return scores

    def _measure(self, conditioned: bytes, transform: MllrTransform | None) -> tuple[str, str, Scores]:
        """Decode a conditioned utterance with the model adapted by ``transform``: (text, phones, scores)."""
        with self._lock:
            d = self._decoder(transform)
            text, g_score, segs = self._decode(d, "commands", conditioned)
            rivals = self._command_scores(d) if text in COMMAND_PHRASES else {}
            phones, p_score, _ = self._decode(d, "phones", conditioned)
        speech = sum(s.end_frame - s.start_frame + 1 for s in segs if not s.word.startswith(("<", "[", "+")))
        return text, phones, _scores(text, g_score, p_score, speech, rivals)

    def measure_pcm(self, pcm: bytes, transform: MllrTransform | None = None) -> Recognition:
        """Recognise one utterance with the model adapted by ``transform``, decided by the fixed thresholds."""
        t0 = time.perf_counter()
        text, phones, scores = self._measure(condition_pcm(pcm), transform)
        return Recognition(text, decide(scores, self.fixed), scores.confidence, phones, time.perf_counter() - t0,
                           scores.margin, scores.runner_up)

    def recognize_pcm(self, pcm: bytes, *, adapted: bool = True) -> Recognition:
        """Recognise one utterance: 16 kHz mono 16-bit little-endian PCM.

        With an enrolment, the utterance is decoded with the model adapted to
        the participant (their MLLR transform, if the enrolment has one) and
        decided by :func:`~interfaces.voice.decision.decide`; when that rejects
        it, it is decoded again with the unadapted model and decided by the
        same rule, which is never stricter than the fixed thresholds unless the
        participant's takes showed a confusion. ``adapted=False``: the
        unadapted model only.
        """
        t0 = time.perf_counter()
        conditioned = condition_pcm(pcm)
        enrolment = self.enrolment
        models = [None] if enrolment is None or enrolment.mllr is None or not adapted else [enrolment.mllr, None]
        match, rejected = None, []
        for transform in models:
            text, phones, scores = self._measure(conditioned, transform)
            if match is None and enrolment is not None and scores.heard is not None:
                match = enrolment.match(pcm)
            accepted = decide(scores, self.fixed, enrolment, match)
            result = Recognition(text, accepted, scores.confidence, phones, time.perf_counter() - t0, scores.margin,
                                 scores.runner_up, match if scores.heard is not None else None)
            log.debug("heard %r (phones %r; %s model): confidence %.1f, margin %.1f over %s, templates %s -> %s",
                      text, phones, "unadapted" if transform is None else "adapted", scores.confidence,
                      scores.margin, scores.runner_up, match, accepted)
            if accepted is not None:
                return result
            rejected.append(result)
        return rejected[0]

    def recognize_audio(self, audio: Any) -> Recognition:
        """Recognise a SpeechRecognition ``AudioData`` (any rate/width; converted)."""
        return self.recognize_pcm(audio.get_raw_data(convert_rate=SAMPLE_RATE_HZ, convert_width=2))

    def recognize_file(self, path: str | os.PathLike[str]) -> Recognition:
        """Recognise one audio file (see :func:`read_wav_pcm16` for the errors)."""
        return self.recognize_pcm(read_wav_pcm16(path))


def _model_paths(model_dir: str | os.PathLike[str] | None) -> dict[str, Path]:
    """The acoustic model, dictionary and phone language model of a pocketsphinx model folder.

    Raises
    ------
    RecognizerError
        If pocketsphinx is not installed or a file is missing.
    """
    try:
        from pocketsphinx import get_model_path
    except ImportError as exc:
        raise RecognizerError("the offline recogniser needs pocketsphinx (pip install pocketsphinx)") from exc
    root = Path(model_dir) if model_dir is not None else Path(get_model_path()) / "en-us"
    paths = {"hmm": root / "en-us", "dict": root / "cmudict-en-us.dict", "phones": root / "en-us-phone.lm.bin"}
    for what, p in paths.items():
        if not p.exists():
            raise RecognizerError(f"pocketsphinx model file {str(p)!r} ({what}) is missing")
    return paths


def _scores(text: str, grammar: int | None, phones: int | None, speech: int, rivals: dict[str, float]) -> Scores:
    """Confidence and margin per speech frame from the two passes' path scores (log units) and the rivals'."""
    heard = COMMAND_PHRASES.get(text)
    if heard is None or grammar is None or phones is None or speech <= 0:
        return Scores(heard, -math.inf, -math.inf)
    if grammar <= _UNDERFLOW or phones <= _UNDERFLOW or speech * _FRAME_S > _MAX_SPEECH_S:
        return Scores(heard, -math.inf, -math.inf)
    others = {phrase: score for phrase, score in rivals.items() if phrase != text}
    if not others:
        return Scores(heard, (grammar - phones) / speech, math.inf)
    best = rivals.get(text, grammar)
    rival = max(others, key=others.__getitem__)
    return Scores(heard, (grammar - phones) / speech, (best - others[rival]) / speech, COMMAND_PHRASES[rival])
