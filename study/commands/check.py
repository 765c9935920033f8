"""``tacnav check``: preflight of every device a session will use (exit 0 only when all pass)."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "preflight: open every device a session uses (robot, sensor, joystick, microphone, display, disk) and report"

#: Exit code when a check fails (study.cli: 4 = a device unavailable).
EXIT_FAILED = 4


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from study.run_mode import domain_option

    parser.add_argument("--protocol", type=Path, required=True, help="protocol file, e.g. protocols/pilot.toml")
    parser.add_argument("--robot", choices=("sim", "dds", "ros2"), required=True, help="robot link")
    parser.add_argument("--domain", type=domain_option, default=None, help="DDS domain id for --robot dds")
    parser.add_argument("--sensor", required=True, metavar="URL|sim",
                        help="tactile sensor port (/dev/ttyACM0, socket://host:port, any pyserial URL) or 'sim'")
    parser.add_argument("--joystick", action="store_true", help="also check the protocol's joystick")
    parser.add_argument("--microphone", action="store_true", help="also check the microphone")
    parser.add_argument("--out", type=Path, default=Path("data"), metavar="DIR",
                        help="where the study will be written (free disk; default data/)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON (for scripts)")


def run(args: argparse.Namespace) -> int:
    from study.preflight import PreflightRequest, run_preflight
    from study.protocol import load_protocol

    protocol = load_protocol(args.protocol)
    report = run_preflight(PreflightRequest(
        protocol=protocol, robot=args.robot, sensor=args.sensor, domain=args.domain,
        joystick=args.joystick, microphone=args.microphone, out=args.out,
    ))
    print(report.to_json() if args.json else report.table())
    return 0 if report.ok else EXIT_FAILED
