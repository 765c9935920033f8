"""``tacnav participant withdraw ID --reason TEXT``: a participant leaves the study; their data stays."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "manage a study's participants: withdraw one (data kept, left out of the analysis, order freed)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    withdraw = sub.add_parser("withdraw", help="mark a participant withdrawn",
                              description="Mark a participant withdrawn: every file is kept, the analysis leaves "
                                          "them out by default, and their Latin-square row goes to the next "
                                          "registration.")
    withdraw.add_argument("participant", metavar="ID", help="the participant's ID, e.g. P03")
    withdraw.add_argument(
        "--reason", required=True, help="why (kept in the participant's folder, not in participants.tsv)"
    )
    withdraw.add_argument("--study", type=Path, default=Path("."), metavar="DIR",
                          help="the study folder (default: the current folder)")


def run(args: argparse.Namespace) -> int:
    from study.counterbalance import next_row
    from study.registry import StudyFolder

    study = StudyFolder.open(args.study)
    row = study.withdraw(args.participant, args.reason)
    active = [r.condition_order for r in study.participants() if r.active]
    _, order = next_row(study.protocol.study.conditions, active)
    print(f"participant {row.participant_id} withdrawn ({row.withdrawn_wall}); data kept in "
          f"{study.layout.sub(row.participant_id)}")
    print(f"next participant's order: {', '.join(order)}")
    return 0
