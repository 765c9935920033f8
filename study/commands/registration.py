"""Shared by the commands that register a participant: the protocol's participant fields.

``--info KEY=VALUE`` (repeatable) gives a field on the command line; in a
live session the fields not given are asked at the experimenter's terminal
(the levels are listed; ``n/a`` when the participant prefers not to say);
a simulated participant, or a terminal that is not interactive, leaves them
``n/a``. Every value is checked against the protocol before anything is
registered.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the CLI builds its parser without importing the study layer
    from study.protocol import ParticipantField

__all__ = ["add_info_argument", "participant_info"]


def add_info_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--info", action="append", default=[], metavar="KEY=VALUE",
                        help="a participant field of the protocol's [participants] (repeatable), e.g. age_band=65-74; "
                             "fields not given are asked at the terminal in a live session")


def participant_info(
    fields: Sequence[ParticipantField], given: Sequence[str], *, ask: Callable[[str], str] | None,
) -> dict[str, str]:
    """The participant fields: ``--info`` values, then (with ``ask``) the missing ones asked one by one.

    Raises
    ------
    ParticipantError
        For a malformed ``--info``, a key the protocol does not define, or a
        value its levels do not allow.
    """
    from study.errors import ParticipantError

    specs = {f.key: f for f in fields}
    info: dict[str, str] = {}
    for item in given:
        key, sep, value = item.partition("=")
        if not sep:
            raise ParticipantError(f"--info {item!r}: expected KEY=VALUE, e.g. handedness=right")
        if key not in specs:
            raise ParticipantError(f"--info {key!r}: not a field of the protocol's [participants]: {list(specs)}")
        info[key] = specs[key].check(value)
    for spec in fields:
        if spec.key in info or ask is None:
            continue
        choices = " / ".join([*spec.levels, "n/a"]) if spec.levels else "text, or n/a"
        while True:
            try:
                info[spec.key] = spec.check(ask(f"{spec.description} [{choices}]: "))
                break
            except ParticipantError as exc:
                print(exc, file=sys.stderr)
    return info
