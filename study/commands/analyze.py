"""``tacnav analyze DATA_DIR [--out DIR]``: the study report (HTML, figures, tables)."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "analyse a study folder: statistics, task metrics, plots and a self-contained HTML report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "data_dir", type=Path, metavar="DATA_DIR", help="the study folder (holds dataset_description.json)"
    )
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR",
        help="where to write the report (default: DATA_DIR/derivatives/report)",
    )
    parser.add_argument(
        "--no-evaluate", dest="evaluate", action="store_false",
        help="do not re-evaluate the calibration windows offline; report the accuracies of the calibration reports",
    )


    parser.add_argument(
        "--include-withdrawn", action="store_true",
        help="analyse withdrawn participants too (by default their data is kept but left out)",
    )


def run(args: argparse.Namespace) -> int:
    from analysis.report import build_report

    path = build_report(args.data_dir, args.out, evaluate=args.evaluate, include_withdrawn=args.include_withdrawn)
    print(path)
    return 0
