"""Files of ``tacnav evaluate``: the CSV table, its Markdown rendering, confusion matrices.

The Markdown table is generated from the CSV's numbers (:func:`markdown_table`
reads the written file back), so the two cannot disagree. Plot functions take
a matplotlib ``ax`` and return it; :func:`write_report` renders with
:class:`matplotlib.figure.Figure` (Agg, no display, no pyplot state).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes

from analysis.evaluation import PAPER_METHODS, PAPER_TABLE_I, EvaluationResult, MethodScore, per_class_metrics
from analysis.plots import confusion_matrix_plot
from interfaces.types import INTENT_LABELS

__all__ = [
    "METHOD_LABELS",
    "confusion_file_stem",
    "dataset_label",
    "format_cell",
    "markdown_table",
    "method_order",
    "plot_confusion",
    "write_report",
]

#: Column headers; ours are marked as ours.
METHOD_LABELS: dict[str, str] = {
    "rbf-svm": "RBF-SVM",
    "mlp": "MLP",
    "mdcm": "MDCM",
    "cnn": "CNN",
    "ck-svm": "CK-SVM",
    "cnn-circular": "CNN-circular (ours)",
}

_KIND_LABELS = {"synthetic": "SYNTHETIC", "real-world": "real-world", "unknown": "recorded, simulated flag missing"}


def format_cell(mean: float, std: float, digits: int = 4) -> str:
    """``"0.9708 ± 0.0188"`` (4 decimals by default, as in Table I); an empty cell for NaN.

    Without a standard deviation (one participant) the cell says so: ``"0.9583 (n=1, no SD)"``.
    """
    if not np.isfinite(mean):
        return ""
    if not np.isfinite(std):
        return f"{mean:.{digits}f} (n=1, no SD)"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def dataset_label(dataset: str, kind: str) -> str:
    """Row label: the dataset's name and whether it is synthetic or real-world."""
    return f"{dataset} ({_KIND_LABELS.get(kind, kind)})"


def method_order(methods: Sequence[str]) -> list[str]:
    """The paper's column order first, then any other methods in the order given."""
    present = list(dict.fromkeys(methods))
    return [m for m in PAPER_METHODS if m in present] + [m for m in present if m not in PAPER_METHODS]


def confusion_file_stem(dataset: str, method: str) -> str:
    """``confusion_<dataset>_<method>`` with anything unsafe in a file name replaced."""
    slug = re.sub(r"[^A-Za-z0-9.-]+", "-", dataset).strip("-") or "dataset"
    return f"confusion_{slug}_{method}"


def markdown_table(csv_path: str | Path, notes: Sequence[str] = ()) -> str:
    """Table I's layout (rows datasets, columns methods) from ``classification.csv``.

    Our rows come from the CSV; the paper's two rows (labelled as the paper's)
    follow for reference, with an empty cell for methods the paper did not run.
    ``notes`` (e.g. participants left out) are listed under the tables.
    """
    table = pd.read_csv(csv_path)
    methods = method_order(table["method"].tolist())
    header = ["Dataset"] + [METHOD_LABELS.get(m, m) for m in methods]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for (dataset, kind), rows in table.groupby(["dataset", "kind"], sort=False):
        by_method = rows.set_index("method")
        n_p, n_s = int(rows["n_participants"].iloc[0]), int(rows["n_seeds"].iloc[0])
        cells = [f"{dataset_label(str(dataset), str(kind))}, {n_p} participants x {n_s} seeds"]
        for m in methods:
            cells.append(
                format_cell(float(by_method.at[m, "mean"]), float(by_method.at[m, "std"]))
                if m in by_method.index else ""
            )
        lines.append("| " + " | ".join(cells) + " |")
    for row, label in (("simulated", "Paper, simulated dataset (Table I)"),
                       ("real-world", "Paper, real-world dataset (Table I)")):
        cells = [label] + [format_cell(*PAPER_TABLE_I[row][m]) if m in PAPER_TABLE_I[row] else "" for m in methods]
        lines.append("| " + " | ".join(cells) + " |")
    times = ["", "Mean wall time of one fit (hyperparameter search included), s:", "",
             "| Dataset | " + " | ".join(METHOD_LABELS.get(m, m) for m in methods) + " |",
             "|" + "---|" * (len(methods) + 1)]
    for (dataset, kind), rows in table.groupby(["dataset", "kind"], sort=False):
        by_method = rows.set_index("method")
        cells = [dataset_label(str(dataset), str(kind))] + [
            f"{float(by_method.at[m, 'fit_seconds_mean']):.2f}" if m in by_method.index else "" for m in methods
        ]
        times.append("| " + " | ".join(cells) + " |")
    intro = [
        "# Intent classification accuracy (the paper's Table I layout)",
        "",
        "Mean ± sample std across participants of each participant's test accuracy "
        "(mean over seeds; per seed a shuffled, stratified 80/20 split of that "
        "participant's windows, hyperparameters chosen inside fit on the 80 %). "
        "SYNTHETIC rows come from the simulated skin, not from people; only a "
        "recorded study marked `simulated: false` is labelled real-world. "
        "The paper's rows are quoted from its Table I for reference.",
        "",
    ]
    tail = ["", "Notes:", ""] + [f"- {note}" for note in notes] if notes else []
    return "\n".join(intro + lines + times + tail) + "\n"


def plot_confusion(ax: Axes, score: MethodScore) -> Axes:
    """Draw the aggregated confusion of ``score`` with per-class recall (R) and precision (P)."""
    metrics = per_class_metrics(score.confusion)
    labels = [str(i) for i in INTENT_LABELS]
    title = (f"{METHOD_LABELS.get(score.method, score.method)} on {dataset_label(score.dataset, score.kind)}\n"
             f"sum over {len(score.participant_ids)} participants x {score.accuracies.shape[1]} seeds; "
             f"accuracy {score.mean:.3f}")
    confusion_matrix_plot(ax, score.confusion, labels, title=title)
    pretty = [label.replace("_", " ") for label in labels]
    ax.set_yticklabels([f"{p}\nR {r:.2f}" for p, r in zip(pretty, metrics["recall"], strict=True)], fontsize=8)
    ax.set_xticklabels([f"{p}\nP {q:.2f}" for p, q in zip(pretty, metrics["precision"], strict=True)],
                       rotation=30, ha="right", fontsize=8)
    return ax


def write_report(result: EvaluationResult, out_dir: str | Path, *, notes: Sequence[str] = ()) -> dict[str, Path]:
    """Write ``classification.csv``, ``classification.md`` and every confusion PNG + CSV.

    Parameters
    ----------
    result : EvaluationResult
    out_dir : str or Path
        Created if missing. Existing files of the same names are replaced.
    notes : sequence of str
        Listed under the Markdown tables (participants left out, and why).

    Returns
    -------
    dict of str to Path
        ``"csv"``, ``"markdown"``, and ``"<stem>.png"`` / ``"<stem>.csv"`` for
        each confusion matrix (stem from :func:`confusion_file_stem`).
    """
    from matplotlib.figure import Figure  # no pyplot: renders with Agg, touches no global backend

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    csv_path = out / "classification.csv"
    result.table().to_csv(csv_path, index=False, float_format="%.6f")
    written["csv"] = csv_path
    md_path = out / "classification.md"
    md_path.write_text(markdown_table(csv_path, notes), encoding="utf-8")
    written["markdown"] = md_path
    for score in result.scores:
        stem = confusion_file_stem(score.dataset, score.method)
        per_class_metrics(score.confusion).to_csv(out / f"{stem}.csv", float_format="%.4f")
        fig = Figure(figsize=(5.2, 4.6), layout="constrained")
        plot_confusion(fig.add_subplot(), score)
        fig.savefig(out / f"{stem}.png", dpi=120)
        written[f"{stem}.csv"] = out / f"{stem}.csv"
        written[f"{stem}.png"] = out / f"{stem}.png"
    return written
