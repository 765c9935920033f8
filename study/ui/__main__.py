"""Preview the study's screens on this machine: ``python -m study.ui {console,questionnaire,calibration}``.

For checking a lab laptop's display (windowed or ``--fullscreen``) before a
session; nothing is recorded. ``--frames N`` stops the console after N frames
and prints the median time per frame; ``--screenshot FILE`` saves the last frame.
The console preview plays a made-up trial along the pilot route.

``python -m study.ui docs-images --out docs/img`` redraws the documentation's
screenshots headless (:mod:`study.ui.doc_images`); run it on purpose after
changing a screen.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from interfaces.compat import tomllib
from interfaces.types import Intent, OdometrySample, Pose2D, Velocity
from study.live import LiveSnapshot
from study.protocol import DEFAULT_PROTOCOL

_PROTOCOL = DEFAULT_PROTOCOL


def _preview_console(protocol: dict[str, Any], args: argparse.Namespace) -> None:
    import pygame

    from study.ui.console import Console

    route = np.array([protocol["room"]["start"][:2], *protocol["task"]["route_out"], protocol["room"]["table_stop"]])
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route, axis=0).T))])
    console = Console(protocol["room"], footprint=protocol["robot"]["footprint"],
                      phase_keys=protocol["task"]["phase_keys"], phases=protocol["task"]["phases"],
                      fullscreen=args.fullscreen)
    clock, times, phase, estop = pygame.time.Clock(), [], "start", False
    trail: list[Pose2D] = []
    frame = 0
    while args.frames is None or frame < args.frames:
        t = frame / 20.0
        s = min(0.1 * t, along[-1])
        x, y = float(np.interp(s, along, route[:, 0])), float(np.interp(s, along, route[:, 1]))
        yaw = math.atan2(y - trail[-1].y, x - trail[-1].x) if trail and s < along[-1] else math.pi
        trail.append(Pose2D(x, y, yaw))
        taxels = np.exp(-((np.arange(11)[:, None] - 5.5 - 3 * math.sin(t / 4)) ** 2) / 4) * np.ones((1, 5))
        intent = Intent.TURN_LEFT if math.sin(t / 4) > 0.3 else Intent.NEUTRAL
        snapshot = LiveSnapshot(
            elapsed_s=t, phase=phase, condition="tactile", participant_id="PREVIEW", taxels=taxels,
            raw_intent=intent, emitted_intent=intent, buffer=(intent,) * 7,
            commanded=Velocity.ZERO if estop else Velocity(0.1, 0.15 if intent is Intent.TURN_LEFT else 0.0),
            measured=OdometrySample(t, x, y, yaw, 0.1, 0.0), trail=tuple(trail[-600:]), estop=estop, simulated=True,
        )
        start = time.perf_counter()
        events = console.update(snapshot)
        times.append(time.perf_counter() - start)
        for event in events:
            if event.kind == "phase" and event.value is not None:
                phase = event.value
            estop = estop or event.kind == "estop"
            if event.kind == "abort":
                args.frames = frame
        frame += 1
        if args.frames is None:
            clock.tick(20)
    if args.screenshot:
        console.save_screenshot(args.screenshot)
    if times:
        print(f"console: {len(times)} frames, median {1e3 * statistics.median(times):.2f} ms per update")
    console.close()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m study.ui``; returns the exit code."""
    parser = argparse.ArgumentParser(prog="python -m study.ui", description=__doc__.splitlines()[0])
    parser.add_argument("screen", choices=["console", "questionnaire", "calibration", "docs-images"])
    parser.add_argument("--protocol", type=Path, default=_PROTOCOL, help="protocol file (default: the pilot)")
    parser.add_argument("--fullscreen", action="store_true", help="fill the screen")
    parser.add_argument("--frames", type=int, default=None, help="console: stop after this many frames")
    parser.add_argument("--screenshot", type=Path, default=None, help="save the last frame (PNG)")
    parser.add_argument("--out", type=Path, default=None, help="docs-images: the folder to write (docs/img)")
    args = parser.parse_args(argv)
    if args.screen == "docs-images" and args.out is None:
        parser.error("docs-images needs --out DIR (docs/img to update the documentation)")
    with args.protocol.open("rb") as f:
        protocol = tomllib.load(f)
    if args.screen == "docs-images":
        import os

        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # drawn headless, the same on every machine
        from study.ui.doc_images import save_doc_images

        for path in save_doc_images(args.out, protocol):
            print(f"wrote {path}")
    elif args.screen == "console":
        _preview_console(protocol, args)
    elif args.screen == "questionnaire":
        from study.protocol import load_protocol
        from study.ui.questionnaire import QuestionnaireAborted, QuestionnaireWindow

        spec = load_protocol(args.protocol, check_controllers=False).questionnaire
        window = QuestionnaireWindow.from_spec(spec, subtitle="(preview)", fullscreen=args.fullscreen)
        try:
            print(window.open().run())
        except QuestionnaireAborted as exc:
            print(exc)
        if args.screenshot:
            window.save_screenshot(args.screenshot)
        window.close()
    else:
        from study.ui.calibration_screen import CalibrationScreen

        screen = CalibrationScreen(fullscreen=args.fullscreen)
        for stage, seconds in (("ready", 3.0), ("recording", 1.0), ("rest", 1.0)):
            end = time.monotonic() + seconds
            while (left := end - time.monotonic()) > 0:
                if "abort" in screen.show_prompt("turn_left", stage=stage, seconds_left=left, sample=1, total=40,
                                                 intent_index=1, n_intents=5):
                    return 1
                time.sleep(1 / 30)
        confusion = np.diag([36, 37, 31, 38, 35]) + 1
        print(screen.ask_accept(float(np.trace(confusion) / confusion.sum()), confusion))
        if args.screenshot:
            screen.save_screenshot(args.screenshot)
        screen.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
