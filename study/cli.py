"""The ``tacnav`` command line: configures logging and turns errors into exit codes.

Exit codes (also in the README), so a script can tell failures apart:

= ==========================================================================
0 ok
1 an unexpected error (a bug, a full disk, anything not below)
2 usage: options that do not go together, a bad option or input value
3 protocol or configuration (a protocol problem, a bad ROS_DOMAIN_ID, a
  missing optional package)
4 a device unavailable (robot link, tactile sensor, joystick, microphone)
5 a data refusal: the command would overwrite, mix or delete recorded data
= ==========================================================================

Every error is one line on stderr (``-v`` adds the traceback to the log).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from interfaces.errors import ConfigurationError, DeviceError, OptionalDependencyError
from study.commands import COMMANDS
from study.errors import DataRefusalError, StorageError

__all__ = ["EXIT_CODES", "build_parser", "exit_code", "main"]

log = logging.getLogger("tacnav")

EXIT_UNEXPECTED = 1
#: (exception type, exit code), the first that matches wins; anything else is 1.
EXIT_CODES: tuple[tuple[type[BaseException], int], ...] = (
    (DataRefusalError, 5),  # before ParticipantError: "already exists" is a refusal
    (ConfigurationError, 3),  # ProtocolError is one
    (OptionalDependencyError, 3),
    (DeviceError, 4),
    (StorageError, EXIT_UNEXPECTED),  # could not write (disk full, permissions)
    (FileNotFoundError, 2),  # a file named on the command line
    (ValueError, 2),  # UsageError, ParticipantError, a bad value given
)


def exit_code(exc: BaseException) -> int:
    """The exit code for an error that ended a command (:data:`EXIT_CODES`)."""
    return next((code for kind, code in EXIT_CODES if isinstance(exc, kind)), EXIT_UNEXPECTED)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with one subparser per available subcommand."""
    parser = argparse.ArgumentParser(
        prog="tacnav",
        description="Tac-Nav: tactile assistive navigation study platform.",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue  # command not built yet
        cmd = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tacnav`` console script; returns the exit code."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # no banner from pygame (workers inherit it)
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    for handler in logging.getLogger().handlers:  # the console keeps this level when a session log asks for INFO
        handler.setLevel(level)
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("tacnav: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # every error becomes one line and its exit code
        if args.verbose:
            log.exception("%s failed", args.command)
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"tacnav {args.command}: error: {message}", file=sys.stderr)
        return exit_code(exc)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
