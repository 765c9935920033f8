"""``tacnav export bids STUDY_DIR OUT_DIR``: the study as a BIDS dataset (``analysis.bids``)."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "export a study folder: `bids STUDY_DIR OUT_DIR` writes a BIDS dataset (motion, events, phenotype, sourcedata)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="export_format", required=True, metavar="FORMAT")
    bids = sub.add_parser("bids", help="a BIDS dataset the official validator accepts (docs/data-format.md)")
    bids.add_argument("study_dir", type=Path, metavar="STUDY_DIR",
                      help="the study folder (holds dataset_description.json)")
    bids.add_argument("out_dir", type=Path, metavar="OUT_DIR", help="the dataset folder to create (new or empty)")


def run(args: argparse.Namespace) -> int:
    from analysis.bids import export_bids
    from study.errors import DataRefusalError

    try:
        result = export_bids(args.study_dir, args.out_dir)
    except FileExistsError as exc:  # an existing dataset is never overwritten (exit 5)
        raise DataRefusalError(str(exc)) from exc
    kind = "SIMULATED " if result.simulated else ""
    print(f"BIDS dataset ({kind}{result.participants} participants, {result.runs} runs): {result.root}")
    if result.withdrawn:
        print(f"withdrawn, left out (their data stays in the study folder): {', '.join(result.withdrawn)}")
    if result.skipped_runs:
        print(f"not finished, kept in sourcedata only: {', '.join(result.skipped_runs)}")
    print(f"check it with: bids-validator-deno {result.root}")
    return 0
