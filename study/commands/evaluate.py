"""``tacnav evaluate``: the paper's Table I and confusion matrices, on synthetic and recorded data."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table

    from analysis.evaluation import EvaluationResult, Participants

HELP = "compare CK-SVM with the baselines (the paper's Table I and confusion matrices)"

SYNTHETIC_DATASETS = ("simulated", "grip")
#: The paper's five methods plus ours (the factory's names).
DEFAULT_METHODS = ("rbf-svm", "mlp", "mdcm", "cnn", "ck-svm", "cnn-circular")
FULL = {"participants": 5, "seeds": 3}
QUICK = {"participants": 2, "seeds": 1}

_EPILOG = f"""\
datasets: "simulated" is the paper-style simulated set (five base patterns,
random rotations, noise; one independent draw per simulated participant);
"grip" is the per-participant grip model of the simulated skin. Both are
SYNTHETIC. A real-world row comes only from recorded calibration sessions:
--data DIR reads DIR/sub-<ID>/calib/sub-<ID>_calib-windows.npz and labels the
row real-world only if the study says simulated: false.

protocol: per participant and seed, a shuffled stratified 80/20 split; the
classifier (hyperparameter search inside fit, on the 80 %) is scored on the
20 %; mean +- std across participants.

--quick: {QUICK['participants']} synthetic participants per dataset and {QUICK['seeds']} seed (instead of
{FULL['participants']} and {FULL['seeds']}), all methods and datasets; about 20 s of CPU, under a
minute on a shared 2-core machine; a smoke check, its numbers are noisy.
A recorded study (--data) is always evaluated on all its participants.

outputs in --out: classification.csv, classification.md (generated from the
CSV), confusion_<dataset>_<method>.png/.csv (summed over participants and
seeds, with per-class precision and recall), evaluation-settings.json.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = _EPILOG
    parser.add_argument("--datasets", nargs="*", choices=SYNTHETIC_DATASETS, default=None, metavar="NAME",
                        help="synthetic datasets: simulated, grip (default: both; give none with --data "
                             "to evaluate only the recording)")
    parser.add_argument("--methods", nargs="+", default=None, metavar="METHOD",
                        help=f"factory names (default: {' '.join(DEFAULT_METHODS)})")
    parser.add_argument("--data", type=Path, default=None, metavar="DIR",
                        help="a study folder of recorded calibration sessions to evaluate too")
    parser.add_argument("--out", type=Path, default=Path("tacnav-evaluate"), metavar="DIR",
                        help="output folder (default: tacnav-evaluate)")
    parser.add_argument("--quick", action="store_true",
                        help=f"{QUICK['participants']} participants per synthetic dataset, {QUICK['seeds']} seed")
    parser.add_argument("--participants", type=int, default=None, metavar="N",
                        help=f"simulated participants per synthetic dataset (default {FULL['participants']})")
    parser.add_argument("--seeds", type=int, default=None, metavar="N",
                        help=f"splits per participant, seeds 0..N-1 (default {FULL['seeds']})")


def _positive(name: str, value: int) -> int:
    from study.errors import UsageError

    if value < 1:
        raise UsageError(f"--{name} must be at least 1, got {value!r}")
    return value


def run(args: argparse.Namespace) -> int:
    import dataclasses
    import json
    import time

    from rich.console import Console

    from analysis.evaluation_report import write_report
    from interfaces.tactile.skin import DEFAULT_SKIN

    preset = QUICK if args.quick else FULL
    n_participants = _positive(
        "participants", preset["participants"] if args.participants is None else args.participants
    )
    seeds = list(range(_positive("seeds", preset["seeds"] if args.seeds is None else args.seeds)))
    out = Console()
    if not out.is_terminal:  # a pipe or a file: room for the whole table
        out = Console(width=160)
    methods = _methods(args, out)
    jobs, excluded = _jobs(args, n_participants, out)

    started = time.perf_counter()
    total = sum(len(p) * len(seeds) * len(methods) for _, _, p in jobs)
    result = _evaluate(jobs, methods, seeds, total)
    elapsed = time.perf_counter() - started
    notes = [f"{pid} of {args.data} not evaluated: {reason}" for pid, reason in excluded.items()]
    written = write_report(result, args.out, notes=notes)
    settings = {
        "methods": methods, "seeds": seeds, "test_size": result.test_size,
        "datasets": [{"name": d, "kind": k, "participants": list(p)} for d, k, p in jobs],
        "excluded_participants": excluded,
        "quick": bool(args.quick), "wall_seconds": round(elapsed, 2),
        "skin_params": dataclasses.asdict(DEFAULT_SKIN),
    }
    (args.out / "evaluation-settings.json").write_text(json.dumps(settings, indent=2) + "\n")

    out.print(_table(result, methods, [(d, k, len(p)) for d, k, p in jobs]))
    n_conf = sum(1 for k in written if k.endswith(".png"))
    out.print(f"{total} fits in {elapsed:.1f} s. Wrote {written['csv']}, {written['markdown']}, "
              f"{n_conf} confusion matrices (PNG + CSV) and evaluation-settings.json in {args.out}/",
              soft_wrap=True)
    return 0


def _methods(args: argparse.Namespace, out: Console) -> list[str]:
    """The factory names to evaluate: ``--methods`` or the default, without the CNNs when torch is missing."""
    import importlib.util

    from interfaces.tactile.factory import methods as known_methods
    from study.errors import UsageError

    methods = list(args.methods or DEFAULT_METHODS)
    if args.methods is None and importlib.util.find_spec("torch") is None:
        methods = [m for m in methods if not m.startswith("cnn")]
        out.print('torch is not installed: skipping cnn and cnn-circular (pip install "tacnav[cnn]")', markup=False)
    unknown = [m for m in methods if m not in known_methods()]
    if unknown:
        raise UsageError(f"unknown method(s) {unknown!r}; expected some of {', '.join(known_methods())}")
    return methods


def _jobs(
    args: argparse.Namespace, n_participants: int, out: Console
) -> tuple[list[tuple[str, str, Participants]], dict[str, str]]:
    """The (dataset, kind, participants) to evaluate, and the recorded participants left out with why."""
    from analysis.evaluation import load_calibration_sets, splittable
    from interfaces.tactile.skin import grip_dataset, paper_dataset
    from study.errors import UsageError

    names = list(SYNTHETIC_DATASETS if args.datasets is None else args.datasets)
    jobs: list[tuple[str, str, Participants]] = []  # (dataset, kind, participants)
    for name in names:
        make = paper_dataset if name == "simulated" else grip_dataset
        jobs.append((name, "synthetic", {f"sim-{i:02d}": make(i) for i in range(1, n_participants + 1)}))
    excluded: dict[str, str] = {}
    if args.data is not None:
        recorded = load_calibration_sets(args.data)
        kept, excluded = splittable(recorded.participants)
        for pid, reason in excluded.items():
            out.print(f"{args.data}: {pid} not evaluated: {reason}", markup=False, soft_wrap=True)
        if kept:
            jobs.append((f"recorded:{recorded.source.resolve().name}", recorded.kind, kept))
        elif not jobs:
            raise ValueError(f"nothing to evaluate: no participant of {args.data} has enough calibration "
                             f"windows for the split ({len(excluded)} left out, see above)")
    if not jobs:
        raise UsageError("nothing to evaluate: give --datasets simulated/grip or --data DIR")
    return jobs, excluded


def _evaluate(
    jobs: list[tuple[str, str, Participants]], methods: list[str], seeds: list[int], total: int
) -> EvaluationResult:
    """Every method on every job's participants and seeds, with a progress bar of ``total`` fits on stderr."""
    import warnings

    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from sklearn.exceptions import ConvergenceWarning

    from analysis.evaluation import evaluate_participants

    result: EvaluationResult | None = None
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=Console(stderr=True)) as progress:
        task = progress.add_task("evaluate", total=total)

        def advance(dataset: str, method: str, pid: str, seed: int) -> None:
            progress.update(task, advance=1, description=f"{dataset} {method} {pid} seed {seed}")

        for dataset, kind, participants in jobs:
            with warnings.catch_warnings():  # L-BFGS stopping at max_iter inside the MLP's search is expected
                warnings.simplefilter("ignore", ConvergenceWarning)
                part = evaluate_participants(participants, methods, seeds, dataset=dataset, kind=kind,
                                             progress=advance)
            result = part if result is None else result + part
    assert result is not None
    return result


def _table(result: EvaluationResult, methods: list[str], rows: list[tuple[str, str, int]]) -> Table:
    """Our rows (dataset, kind, n participants) and the paper's Table I rows, in Table I's layout."""
    from rich.table import Table

    from analysis.evaluation import PAPER_TABLE_I
    from analysis.evaluation_report import METHOD_LABELS, dataset_label, format_cell, method_order

    ordered = method_order(methods)
    table = Table(title="Intent classification accuracy, mean ± std across participants (Table I layout)")
    table.add_column("dataset")
    for m in ordered:
        table.add_column(METHOD_LABELS.get(m, m), justify="right")
    for dataset, kind, n in rows:
        cells = [format_cell(result.score(dataset, m).mean, result.score(dataset, m).std, digits=3) for m in ordered]
        table.add_row(f"{dataset_label(dataset, kind)}, n={n}", *cells)
    for row in ("simulated", "real-world"):
        table.add_row(f"[dim]paper's Table I, {row}[/dim]",
                      *[f"[dim]{format_cell(*PAPER_TABLE_I[row][m], digits=3)}[/dim]" if m in PAPER_TABLE_I[row] else ""
                        for m in ordered])
    return table
