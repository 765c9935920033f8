"""``tacnav voice recognize FILE.wav`` and ``tacnav voice enrol``: offline voice commands.

``recognize`` prints ``turn_left``, ``turn_right``, ``speed_up`` or ``stop``, or nothing when
the utterance is not one of the commands (rejected), and exits 0 either way.
A missing or unreadable file is a one-line error (exit 2, from ``tacnav``).
``recognize --enrolment FILE.json`` uses a participant's enrolment.

``enrol --out FILE.json turn_left=a.wav turn_left=b.wav ...`` fits an
enrolment from recordings of a participant saying each command
(:mod:`interfaces.voice.enrolment`) and writes it as JSON.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

HELP = "voice commands: `recognize FILE.wav` prints the recognised command, or nothing; `enrol` fits a participant"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="voice_command", required=True, metavar="ACTION")
    rec = sub.add_parser("recognize", help="recognise one utterance in a WAV file (offline pocketsphinx)")
    rec.add_argument("file", type=Path, help="16-bit PCM WAV (any rate; mono or stereo), AIFF or FLAC")
    rec.add_argument(
        "--protocol", type=Path, default=None,
        help="take the rejection thresholds from this protocol's [conditions.voice] (default: built-in)",
    )
    rec.add_argument(
        "--enrolment", type=Path, default=None,
        help="a participant's enrolment (from `tacnav voice enrol` or a session's calib/voice-enrolment.json)",
    )
    rec.add_argument(
        "--explain", action="store_true",
        help="also write what was heard, the confidence and the thresholds to stderr",
    )


    enr = sub.add_parser("enrol", help="fit a participant's enrolment from WAVs of each command")
    enr.add_argument("takes", nargs="+", metavar="COMMAND=FILE.wav",
                     help="a command (turn_left, turn_right, speed_up, stop) and a recording of it being said")
    enr.add_argument("--out", type=Path, required=True, help="where to write the enrolment JSON")
    enr.add_argument("--protocol", type=Path, default=None, help="as for recognize")


def _recognizer(args: argparse.Namespace, enrolment: Any = None) -> tuple[Any, Any]:
    from interfaces.voice import VoiceConfig, offline_recognizer

    config = VoiceConfig()
    if args.protocol is not None:
        from study.protocol import load_protocol

        config = load_protocol(args.protocol).controller_config("voice")
    return config, offline_recognizer(config, enrolment)


def _enrol(args: argparse.Namespace) -> int:
    from interfaces.types import Intent
    from interfaces.voice import enrol_pcm, read_wav_pcm16
    from study.calibration import save_voice_enrolment
    from study.errors import UsageError

    takes = []
    for take in args.takes:
        name, sep, file = take.partition("=")
        try:
            command = Intent(name)
        except ValueError:
            command = None
        if not sep or not file or command is None or command is Intent.NEUTRAL:
            raise UsageError(f"{take!r}: expected COMMAND=FILE.wav with COMMAND one of turn_left, turn_right, "
                             "speed_up, stop")
        takes.append((command, Path(file)))
    _, recognizer = _recognizer(args)
    enrolment = enrol_pcm(recognizer, [(command, read_wav_pcm16(file)) for command, file in takes])
    save_voice_enrolment(enrolment, args.out)
    pairs = ", ".join(" / ".join(sorted(c.value for c in pair)) for pair in sorted(
        enrolment.confusable, key=lambda p: sorted(c.value for c in p))) or "none"
    templates = (
        f"{sum(map(len, enrolment.templates.values()))} takes as templates" if enrolment.templates else "no templates"
    )
    print(f"moving commands accepted at confidence >= {enrolment.min_confidence_move:.1f}; "
          f"confusable: {pairs}; {templates}; wrote {args.out}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.voice_command == "enrol":
        return _enrol(args)
    from interfaces.voice import parse_command

    enrolment = None
    if args.enrolment is not None:
        from study.calibration import load_voice_enrolment

        enrolment = load_voice_enrolment(args.enrolment)
    config, recognizer = _recognizer(args, enrolment)
    result = recognizer.recognize_file(args.file)
    if result.command is not None:
        print(result.command.value)
    if args.explain:
        runner_up = "none" if result.runner_up is None else result.runner_up.value
        need = recognizer.min_margin_for(parse_command(result.text), result.runner_up)
        match = result.template
        templates = "" if match is None else (
            f", templates nearest {match.nearest.value} (ratio {match.ratio:.2f}, {match.relative:.2f} x own takes)")
        print(
            f"heard {result.text!r} (phones {result.phones!r}), confidence {result.confidence:.1f} "
            f"(accept moving >= {recognizer.min_confidence_move:g}, stop >= {config.min_confidence_stop:g}), "
            f"margin {result.margin:.1f} over {runner_up} (moving needs >= {need:g}){templates}, "
            f"{1000 * result.latency_s:.0f} ms",
            file=sys.stderr,
        )
    return 0
