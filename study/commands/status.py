"""``tacnav status STUDY_DIR``: who is done, who is in progress, which order the next participant gets."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "show a study's participants (done, in progress, withdrawn) and the next participant's condition order"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("study", type=Path, metavar="STUDY_DIR", help="the study folder")


def run(args: argparse.Namespace) -> int:
    from study.registry import StudyFolder
    from study.status import format_status, study_status

    study = StudyFolder.open(args.study)
    print(f"study {study.protocol.study.name} in {study.layout.root}")
    print(format_status(study_status(study), len(study.protocol.study.conditions)))
    return 0
