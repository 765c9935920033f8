"""``tacnav voice recognize FILE.wav``: recognise one voice command offline.

Prints ``turn_left``, ``turn_right``, ``speed_up`` or ``stop``, or nothing when
the utterance is not one of the commands (rejected), and exits 0 either way.
A missing or unreadable file is a one-line error (exit 2, from ``tacnav``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "voice commands: `recognize FILE.wav` prints the recognised command, or nothing"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="voice_command", required=True, metavar="ACTION")
    rec = sub.add_parser("recognize", help="recognise one utterance in a WAV file (offline pocketsphinx)")
    rec.add_argument("file", type=Path, help="16-bit PCM WAV (any rate; mono or stereo), AIFF or FLAC")
    rec.add_argument(
        "--protocol", type=Path, default=None,
        help="take the rejection thresholds from this protocol's [conditions.voice] (default: built-in)",
    )
    rec.add_argument(
        "--explain", action="store_true",
        help="also write what was heard, the confidence and the thresholds to stderr",
    )


def run(args: argparse.Namespace) -> int:
    from interfaces.voice import SphinxCommandRecognizer, VoiceConfig

    config = VoiceConfig()
    if args.protocol is not None:
        from study.protocol import load_protocol

        config = load_protocol(args.protocol).controller_config("voice")
    recognizer = SphinxCommandRecognizer(
        min_confidence_move=config.min_confidence_move, min_confidence_stop=config.min_confidence_stop,
        min_margin_move=config.min_margin_move,
    )
    result = recognizer.recognize_file(args.file)
    if result.command is not None:
        print(result.command.value)
    if args.explain:
        print(
            f"heard {result.text!r} (phones {result.phones!r}), confidence {result.confidence:.1f} "
            f"(accept moving >= {config.min_confidence_move:g}, stop >= {config.min_confidence_stop:g}), "
            f"margin {result.margin:.1f} (moving needs >= {config.min_margin_move:g}), "
            f"{1000 * result.latency_s:.0f} ms",
            file=sys.stderr,
        )
    return 0
