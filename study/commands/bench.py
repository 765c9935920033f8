"""``tacnav bench``: run the benchmark suites and write their figures as JSON."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import sys
from pathlib import Path

HELP = "measure performance figures (see BENCHMARKS.md) and write them as JSON"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from study.bench import SUITES

    parser.add_argument("--out", type=Path, default=None, help="write the JSON here (default: stdout)")
    parser.add_argument(
        "--only", action="append", choices=sorted(SUITES), default=None, help="run only these suites"
    )
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (for smoke tests)")


def machine_facts() -> dict[str, object]:
    """The facts about this machine that a benchmark figure depends on."""
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
    }


def run(args: argparse.Namespace) -> int:
    from study.bench import SUITES

    results: dict[str, object] = {"machine": machine_facts()}
    for name, module_name in SUITES.items():
        if args.only and name not in args.only:
            continue
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue
        print(f"bench: {name} ...", file=sys.stderr)
        results[name] = module.run(quick=args.quick)
    text = json.dumps(results, indent=2, sort_keys=True)
    if args.out is None:
        print(text)
    else:
        args.out.write_text(text + "\n")
        print(f"bench: wrote {args.out}", file=sys.stderr)
    return 0
