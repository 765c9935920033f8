"""``tacnav demo``: the whole simulated study (calibration, three conditions, questionnaires) and its report."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "run the whole pilot study with simulated participants, then write the report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--participants", type=int, default=6, metavar="N",
                        help="simulated participants (a multiple of 6 balances the orders; default 6)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the simulated participants")
    parser.add_argument("--out", type=Path, default=Path("tacnav-out"), metavar="DIR",
                        help="study folder to create (default: tacnav-out)")
    parser.add_argument("--protocol", type=Path, default=None, help="protocol file (default: protocols/pilot.toml)")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing simulated study in --out (real data is never replaced)")
    parser.add_argument("--no-report", action="store_true", help="skip the analysis")
    parser.add_argument("--jobs", type=int, default=None, metavar="J",
                        help="participants simulated in parallel processes (default: min(2, CPUs))")
    parser.add_argument("--lsl", action="store_true",
                        help="stream every trial to LabStreamingLayer (needs tacnav[lsl]; 127.0.0.1 only, docs/lsl.md)")


def run(args: argparse.Namespace) -> int:
    import os
    import sys

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from study.demo import DEFAULT_PROTOCOL, run_demo
    from study.protocol import load_protocol

    protocol = load_protocol(args.protocol or DEFAULT_PROTOCOL)
    stages_per = 2 + 2 * len(protocol.study.conditions)  # calibration, (running, questionnaire) x n, interview
    total = args.participants * stages_per + 1
    with Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(), transient=False, redirect_stderr=False,
    ) as progress:
        task = progress.add_task("simulated study", total=total)

        def on_progress(pid: str, stage: str, condition: str | None) -> None:
            if stage == "briefing":
                return
            where = f"{pid} {stage}" + (f" ({condition})" if condition else "")
            progress.update(task, advance=1, description=where)

        result = run_demo(
            args.out, participants=args.participants, seed=args.seed, protocol=protocol,
            force=args.force, report=not args.no_report, on_progress=on_progress,
            jobs=args.jobs if args.jobs is not None else min(2, os.cpu_count() or 1), lsl=args.lsl,
        )
        progress.update(task, completed=total, description="done")
    if result.warning:
        print(f"tacnav demo: note: {result.warning}", file=sys.stderr)
    print(f"study data: {result.data_dir}  ({len(result.participants)} simulated participants, "
          f"{result.seconds:.0f} s)")
    if result.report is not None:
        print(f"report: {result.report}")
    elif args.no_report:
        print("report: skipped (--no-report); run: tacnav analyze " + str(result.data_dir))
    else:
        print("report: not written (the analysis is not available; see the log)")
    return 0
