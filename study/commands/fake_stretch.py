"""``tacnav fake-stretch``: a DDS stand-in for stretch_driver (cmd_vel in, odom out)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

HELP = "run a DDS stand-in for stretch_driver (cmd_vel in, odom out at 30 Hz) until interrupted"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--domain", type=int, default=None, help="DDS domain id (default: ROS_DOMAIN_ID, else 0)")
    parser.add_argument(
        "--mode",
        choices=["position", "navigation"],
        default="position",
        help="start mode; like stretch_driver, Twists are obeyed only in navigation mode (default: position)",
    )
    parser.add_argument(
        "--loopback",
        action="store_true",
        help="use the project's loopback-only Cyclone profile if CYCLONEDDS_URI is unset",
    )
    parser.add_argument("--protocol", default=None, help="take the base's limits from this protocol's [robot] table")


def run(args: argparse.Namespace) -> int:
    from interfaces.stretch.dds_config import check_domain, describe_config, domain_from_env, use_loopback_profile
    from interfaces.stretch.fake_stretch import FakeStretch
    from interfaces.stretch.kinematics import BaseParams

    if args.loopback:
        use_loopback_profile()
    params = BaseParams()
    if args.protocol:
        from interfaces.compat import tomllib

        with open(args.protocol, "rb") as f:
            params = BaseParams.from_mapping(tomllib.load(f))
    domain = domain_from_env() if args.domain is None else check_domain(args.domain)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())

    def ready() -> None:
        print(f"fake-stretch: ready on domain {domain}, {args.mode} mode; {describe_config()}", flush=True)

    FakeStretch(domain, params, mode=args.mode).run(stop, ready)
    print("fake-stretch: stopped", file=sys.stderr)
    return 0
