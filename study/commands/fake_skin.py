"""``tacnav fake-skin``: a stand-in for the tactile sensor board on a pseudo-terminal or a loopback socket.

It streams the documented wire format (``docs/tactile-realtime.md``) at the
board's rate from a simulated hand (``interfaces.tactile.fake_hand``) with
optional faults (``interfaces.tactile.fake_board``), prints the port to open
(``--sensor`` of ``tacnav session``, ``calibrate`` and ``check``) and runs
until Ctrl-C (or ``--duration``). It never listens off 127.0.0.0/8.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from interfaces.tactile.fake_board import BoardFaults, FramePort
    from interfaces.tactile.fake_hand import Hand, KeyHand

HELP = "stand in for the tactile sensor board: the wire format on a pseudo-terminal or a loopback socket"

_EPILOG = """\
hand (what the simulated participant holds):
  --script FILE          a timed list of intents, e.g. lines "0 neutral", "1.5 speed_up",
                         "6 release", optional last line "repeat 12" (docs/tactile-realtime.md)
  --follow-prompts FILE  the cue file of a dry-run session (tacnav session --dry-run
                         --prompt-cues FILE): follows the calibration prompts, then plays
                         --script (or holds neutral) in each tactile trial
  --keys                 live keys: w speed up, a turn left, d turn right, s stop (held
                         by auto-repeat; back to neutral when let go), x let go, q quit
  (default: --keys on a terminal, otherwise a steady neutral hold)

fault times (--unplug-after, --stall-after) count from the start of the script:
the fake skin's start, or with --follow-prompts the start of each tactile trial.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = _EPILOG
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--listen", metavar="127.0.0.1:PORT", default=None,
                       help="serve socket://127.0.0.1:PORT instead of a pseudo-terminal (loopback only; PORT 0: any)")
    where.add_argument("--link", type=Path, default=None, metavar="PATH",
                       help="keep a symlink to the pseudo-terminal here (a stable name across re-plugs)")
    parser.add_argument("--text", action="store_true", help="send text lines (55 integers) instead of binary frames")
    hand = parser.add_argument_group("hand")
    hand.add_argument("--script", type=Path, default=None, metavar="FILE", help="a timed list of intents")
    hand.add_argument("--follow-prompts", type=Path, default=None, metavar="FILE",
                      help="follow a dry-run session's cue file (calibration prompts, trial starts)")
    hand.add_argument("--keys", action="store_true", help="live keys on this terminal (see below)")
    hand.add_argument("--participant", type=int, default=1, metavar="N",
                      help="whose simulated grip (interfaces.tactile.skin.participant_grip; default 1)")
    hand.add_argument("--seed", type=int, default=0, help="noise, re-grips and faults (default 0)")
    board = parser.add_argument_group("board")
    board.add_argument("--rate", type=float, default=50.0, metavar="HZ", help="frame rate (default 50)")
    board.add_argument("--jitter-ms", type=float, default=2.0, metavar="MS",
                       help="standard deviation of each frame's delay (default 2 ms)")
    board.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    faults = parser.add_argument_group("faults")
    faults.add_argument("--garbage-rate", type=float, default=0.0, metavar="P",
                        help="probability per frame of a burst of random bytes before it")
    faults.add_argument("--drop-rate", type=float, default=0.0, metavar="P",
                        help="probability per frame that it is not sent (a sequence gap)")
    faults.add_argument("--crc-errors", type=float, default=0.0, metavar="P",
                        help="probability per frame of a flipped byte (bad CRC; binary only)")
    faults.add_argument("--dead-taxels", nargs="+", default=[], metavar="ROW,COL[:short]",
                        help="taxels that read the no-touch baseline (open) or full scale (short)")
    faults.add_argument("--unplug-after", type=float, default=None, metavar="S",
                        help="the port disappears S seconds into the script")
    faults.add_argument("--unplug-for", type=float, default=2.0, metavar="S",
                        help="... and comes back after S seconds (default 2; inf: never)")
    faults.add_argument("--stall-after", type=float, default=None, metavar="S",
                        help="nothing is sent from S seconds into the script (the port stays)")
    faults.add_argument("--stall-for", type=float, default=2.0, metavar="S",
                        help="... for S seconds (default 2; inf: for good)")


def _faults(args: argparse.Namespace) -> BoardFaults:
    from interfaces.tactile.fake_board import BoardFaults, parse_dead_taxel

    if args.text and args.crc_errors:
        raise ValueError("--crc-errors needs binary frames: text lines carry no CRC (drop --text)")
    try:
        return BoardFaults(
            garbage_rate=args.garbage_rate, drop_rate=args.drop_rate, crc_errors=args.crc_errors,
            dead_taxels=tuple(parse_dead_taxel(d) for d in args.dead_taxels),
            unplug_after_s=args.unplug_after, unplug_for_s=args.unplug_for,
            stall_after_s=args.stall_after, stall_for_s=args.stall_for,
        )
    except ValueError as exc:  # name the option, not the field
        field, _, rest = str(exc).partition(" ")
        option = "--" + field.removesuffix("_s").replace("_", "-")
        raise ValueError(f"{option} {rest.removeprefix('= ')}" if field in _FAULT_FIELDS else str(exc)) from None


_FAULT_FIELDS = ("garbage_rate", "drop_rate", "crc_errors", "unplug_after_s", "unplug_for_s", "stall_after_s",
                 "stall_for_s")


def _hand(args: argparse.Namespace, start: float, keys_wanted: bool) -> tuple[Hand, str]:
    import numpy as np

    from interfaces.tactile.fake_hand import CueTail, HandScript, KeyHand, PromptHand, ScriptedHand
    from interfaces.types import Intent

    script = HandScript.load(args.script) if args.script is not None else None
    if args.follow_prompts is not None:
        rng = np.random.default_rng([args.seed, 0x6375])  # reaction times
        what = f"follows the prompts in {args.follow_prompts}" + (f", then {args.script}" if script else "")
        return PromptHand(CueTail(args.follow_prompts), script, rng), what
    if script is not None:
        return ScriptedHand(script, start), f"script {args.script}"
    if keys_wanted:
        return KeyHand(), "keys: w speed up, a turn left, d turn right, s stop, x let go, q quit"
    return ScriptedHand(HandScript(((0.0, Intent.NEUTRAL),)), start), "a steady neutral hold"


def _port(args: argparse.Namespace) -> FramePort:
    from interfaces.tactile.fake_ports import ListenPort, PtyPort, parse_listen_address

    if args.listen is not None:
        host, port = parse_listen_address(args.listen)
        return ListenPort(host, port)
    return PtyPort(args.link)


@contextlib.contextmanager
def _key_reader(hand: KeyHand, stop: threading.Event) -> Iterator[None]:
    """Read single keys from the terminal (cbreak mode, restored after) into ``hand``."""
    import termios
    import tty

    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    tty.setcbreak(fd)  # one key at a time, no echo; Ctrl-C still interrupts

    def read() -> None:
        while not stop.is_set():
            if not select.select([fd], [], [], 0.1)[0]:
                continue
            data = os.read(fd, 32)
            if not data:
                return
            for key in data.decode("ascii", "ignore"):
                if key == "q":
                    stop.set()
                    return
                hand.press(key, time.monotonic())

    thread = threading.Thread(target=read, name="fake-skin-keys", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=1.0)
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from interfaces.tactile.fake_board import FakeBoard, FakeSkin
    from interfaces.tactile.fake_hand import GripRenderer, KeyHand
    from interfaces.tactile.skin import participant_grip

    faults = _faults(args)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration {args.duration!r}: expected a positive number of seconds")
    if args.keys and (args.script is not None or args.follow_prompts is not None):
        raise ValueError("--keys is a hand of its own: give it alone, or --script, or --follow-prompts [--script]")
    keys_wanted = args.keys or (args.script is None and args.follow_prompts is None and sys.stdin.isatty())
    if keys_wanted and not sys.stdin.isatty():
        raise ValueError("--keys needs a terminal on stdin")
    start = time.monotonic()
    hand, hand_text = _hand(args, start, keys_wanted)
    # One stream each, so the hand's placements do not change with the faults or the jitter asked for.
    noise_rng, hold_rng, board_rng, timing_rng = (
        np.random.default_rng([args.seed, k]) for k in (0x6E, 0x68, 0x62, 0x74))
    fmt: Literal["text", "binary"] = "text" if args.text else "binary"
    board = FakeBoard(fmt, faults, board_rng)
    stop = threading.Event()

    def say(message: str) -> None:  # the monotonic stamp is the clock of the session's logs (t_mono)
        now = time.monotonic()
        print(f"fake-skin: {now - start:7.2f} s  {message} [t_mono {now:.3f}]", flush=True)

    port = _port(args)
    try:
        skin = FakeSkin(port, board, hand, GripRenderer(participant_grip(args.participant), noise_rng, hold_rng),
                        rate_hz=args.rate, jitter_s=args.jitter_ms / 1000.0, rng=timing_rng, on_event=say)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        if args.duration is not None:
            threading.Timer(args.duration, stop.set).start()
        print(f"fake-skin: ready on {port.url} ({fmt} frames at {args.rate:g} Hz; hand: {hand_text}; "
              f"grip of simulated participant {args.participant})", flush=True)
        if args.unplug_after is not None and args.listen is None and args.link is None:
            print("fake-skin: note: without --link the pseudo-terminal's name changes when it is plugged in "
                  "again; a session will not find it", file=sys.stderr, flush=True)
        keys = _key_reader(hand, stop) if isinstance(hand, KeyHand) else contextlib.nullcontext()
        with keys:
            skin.run(stop)
    finally:
        port.close()
    s = board.stats
    print(f"fake-skin: stopped after {time.monotonic() - start:.1f} s: {s.frames_sent} frames sent, "
          f"{s.frames_dropped} dropped, {s.crc_corrupted} with a bad CRC, {s.garbage_bytes} garbage bytes, "
          f"{s.unsent} unsent (no host), {s.unplugs} unplugs, {s.stalls} stalls", flush=True)
    return 0
