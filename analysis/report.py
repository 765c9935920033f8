"""Build the study report: tables (CSV), figures (PNG and SVG) and one self-contained HTML.

:func:`analyze` computes every table from a loaded study; :func:`build_report`
writes them, draws the figures and renders the HTML (:mod:`analysis.html`).
Every number in the report is in a CSV with the per-participant values it
comes from.
"""

from __future__ import annotations

import io
import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from analysis import plots
from analysis.classification import summarize_classification
from analysis.integrity import integrity_table
from analysis.loading import Study, load_study
from analysis.order_effects import position_balance, position_effects
from analysis.ratings import oriented_ratings, rating_items, summarize_ratings
from analysis.results import Analysis, FigureFile
from analysis.statistics import FriedmanResult, WilcoxonResult, within_subject_tests
from analysis.task_metrics import METRICS, Trace, load_traces, task_metrics
from analysis.timelines import run_timeline, timeline_plot
from analysis.tlx import raw_tlx, weighted_tlx
from analysis.wide import ratings_wide, wide_by_condition

if TYPE_CHECKING:
    from interfaces.stretch.room import Room

__all__ = ["Analysis", "FigureFile", "analyze", "build_report", "default_out_dir"]

log = logging.getLogger(__name__)

# Task metrics that get a box plot and a test (the rest are in the tables).
PLOTTED_METRICS = (
    "time_total_s", "path_length_m", "time_stopped_s", "n_commands", "n_stops", "n_near_misses",
)


def default_out_dir(data_dir: Path | str) -> Path:
    """``DATA_DIR/derivatives/report``, BIDS-style."""
    return Path(data_dir) / "derivatives" / "report"


def _results_frame(results: list[FriedmanResult] | list[WilcoxonResult]) -> pd.DataFrame:
    return pd.DataFrame([asdict(r) for r in results])


@dataclass(frozen=True)
class _Tests:
    """One family's long table (participant, condition, metric, value), its metrics and its test results."""

    long: pd.DataFrame
    metrics: list[str]
    friedman: list[FriedmanResult]
    wilcoxon: list[WilcoxonResult]


def analyze(study: Study, *, evaluate: bool = True) -> Analysis:
    """Compute every table and test of the report."""
    from interfaces.stretch.room import Room

    conditions = plots.ordered_conditions(study.conditions)
    room = Room.from_mapping(study.protocol)
    tables: dict[str, pd.DataFrame] = {}
    ratings = _rating_tables(study, conditions, tables)
    n_complete = int((tables["ratings_per_participant"].groupby("participant_id")["condition"].nunique()
                      == len(conditions)).sum())
    traces = load_traces(study, room)
    task = _task_tables(study, room, traces, conditions, tables)

    # order (position) effects: the same metrics by run position
    positions_long = pd.concat([ratings.long, task.long], ignore_index=True)
    positions, f_positions = position_effects(positions_long, study.participants, len(conditions),
                                              metrics=[*ratings.metrics, *task.metrics])
    tables["position_summary"] = positions
    tables["position_friedman"] = _results_frame(f_positions)
    tables["position_balance"] = position_balance(study.participants, conditions).reset_index()
    timelines = {(r.participant_id, r.condition): run_timeline(r, traces.get((r.participant_id, r.condition)))
                 for r in study.runs}

    classification = summarize_classification(study, evaluate=evaluate)
    if classification is not None:
        tables["classification_per_participant"] = classification.per_participant
        tables["classification_confusion"] = classification.confusion_frame().reset_index()

    tables["participants"] = pd.concat([study.participants, study.withdrawn], ignore_index=True)  # as read
    tables["data_integrity"] = integrity_table(study)
    return Analysis(
        study=study,
        conditions=conditions,
        tables=tables,
        friedman={"ratings": ratings.friedman, "task": task.friedman},
        wilcoxon={"ratings": ratings.wilcoxon, "task": task.wilcoxon},
        traces=traces,
        classification=classification,
        n_complete=n_complete,
        position_friedman=f_positions,
        timelines=timelines,
        room=room,
    )


def _rating_tables(study: Study, conditions: list[str], tables: dict[str, pd.DataFrame]) -> _Tests:
    """The ratings' and the TLX's tables (added to ``tables``) and their within-subject tests."""
    scored = oriented_ratings(study.ratings, study.protocol)
    tables["ratings_per_participant"] = scored[
        ["participant_id", "condition", "item", "label", "value", "inverted", "score", "simulated"]
    ]
    tables["ratings_summary"] = summarize_ratings(study.ratings, study.protocol, conditions)
    tlx = raw_tlx(study.ratings, study.protocol, conditions)
    tables["raw_tlx_per_participant"] = tlx
    scores = [tlx.assign(metric="raw_tlx").rename(columns={"raw_tlx": "value"})]
    weighted = None
    if not study.tlx_pairs.empty:
        weighted = weighted_tlx(study.ratings, study.tlx_pairs, study.protocol, conditions)
        tables["weighted_tlx_per_participant"] = weighted
        scores.append(weighted.assign(metric="weighted_tlx").rename(columns={"weighted_tlx": "value"}))
    items = [item.key for item in rating_items(study.protocol)]
    tables["ratings_wide"] = ratings_wide(study.ratings, tlx, study.participants, items=items, conditions=conditions,
                                          weighted_tlx=weighted)
    tests_long = pd.concat(
        [
            scored[["participant_id", "condition", "item", "score"]].rename(
                columns={"item": "metric", "score": "value"}
            ),
            *(s[["participant_id", "condition", "metric", "value"]] for s in scores),
        ],
        ignore_index=True,
    )
    rating_metrics = [*items, "raw_tlx", *(["weighted_tlx"] if weighted is not None else [])]
    f_ratings, w_ratings = within_subject_tests(tests_long, value="value", metric="metric", conditions=conditions,
                                                metrics=rating_metrics)
    tables["ratings_friedman"] = _results_frame(f_ratings)
    tables["ratings_wilcoxon"] = _results_frame(w_ratings)
    return _Tests(tests_long, rating_metrics, f_ratings, w_ratings)


def _task_tables(study: Study, room: Room, traces: dict[tuple[str, str], Trace], conditions: list[str],
                 tables: dict[str, pd.DataFrame]) -> _Tests:
    """The task metrics' tables (added to ``tables``) and the within-subject tests of the plotted ones."""
    metrics = task_metrics(study, room, traces)
    tables["task_metrics_per_run"] = metrics
    tables["task_metrics_wide"] = wide_by_condition(metrics, study.participants, metrics=list(METRICS),
                                                    conditions=conditions)
    tables["task_metrics_summary"] = _task_summary(metrics, conditions)
    task_long = metrics.melt(id_vars=["participant_id", "condition"], value_vars=list(PLOTTED_METRICS),
                             var_name="metric", value_name="value")
    task_long["value"] = task_long["value"].astype(float)
    f_task, w_task = within_subject_tests(task_long, value="value", metric="metric", conditions=conditions,
                                          metrics=PLOTTED_METRICS)
    tables["task_friedman"] = _results_frame(f_task)
    tables["task_wilcoxon"] = _results_frame(w_task)
    return _Tests(task_long, list(PLOTTED_METRICS), f_task, w_task)


def _task_summary(metrics: pd.DataFrame, conditions: list[str]) -> pd.DataFrame:
    """n, mean, std, median, min and max of every task metric per condition."""
    rows = []
    for key, info in METRICS.items():
        for condition in conditions:
            v = metrics.loc[metrics["condition"] == condition, key].astype(float).dropna()
            rows.append({
                "metric": key, "label": info.label, "unit": info.unit, "condition": condition, "n": int(v.size),
                "mean": v.mean() if v.size else float("nan"),
                "std": v.std(ddof=1) if v.size > 1 else float("nan"),
                "median": v.median() if v.size else float("nan"),
                "min": v.min() if v.size else float("nan"), "max": v.max() if v.size else float("nan"),
            })
    return pd.DataFrame(rows)


def _save(fig: Figure, name: str, title: str, out: Path, *, svg: bool = True, dpi: int = 150,
          tight: bool = True) -> FigureFile:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight" if tight else None)
    png = buf.getvalue()
    paths: tuple[Path, ...] = (out / f"{name}.png", out / f"{name}.svg") if svg else (out / f"{name}.png",)
    paths[0].parent.mkdir(parents=True, exist_ok=True)
    paths[0].write_bytes(png)
    if svg:
        fig.savefig(paths[1], format="svg", bbox_inches="tight")
    return FigureFile(name, title, png, paths)


def _ratings_participants_figure(result: Analysis, out: Path) -> FigureFile:
    study, conditions = result.study, result.conditions
    scored = result.tables["ratings_per_participant"]
    labels = dict(zip(scored["item"], scored["label"], strict=False))
    items = list(dict.fromkeys(result.tables["ratings_summary"]["item"]))
    cols = min(4, max(1, len(items)))
    rows = -(-len(items) // cols)
    fig = Figure(figsize=(2.5 * cols + 0.6, 2.3 * rows + 0.3), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    colors = plots.participant_colors(study.participant_ids)
    scale = tuple(study.protocol["questionnaire"]["scale"])
    for ax, item in zip(axes, items, strict=False):
        plots.ratings_paired_plot(ax, scored[scored["item"] == item], conditions=conditions, colors=colors,
                                  scale=scale, title=labels.get(item, item))
    for ax in axes[len(items):]:
        ax.set_visible(False)
    handles = [Line2D([], [], color=colors[pid], marker="o", markersize=4, label=pid.removeprefix("sub-"))
               for pid in study.participant_ids]
    fig.legend(handles=handles, loc="outside right upper", fontsize=7, title="participant", title_fontsize=7)
    fig.supylabel("score (higher is better)", fontsize=8)
    return _save(fig, "ratings_participants", "Every participant's scores, joined across conditions "
                 "(black bar: mean; \u2020 inverted)", out)


def _timeline_figures(result: Analysis, out: Path) -> list[FigureFile]:
    """One PNG per participant: their runs in run order, two panels each (figures/timelines/)."""
    protocol = result.study.protocol
    figures = []
    orders = dict(zip(result.study.participants["participant_id"], result.study.participants["condition_order"],
                      strict=True))
    for pid in result.study.participant_ids:
        order = [c.strip() for c in str(orders[pid]).split(",")]
        runs = [(c, result.timelines[(pid, c)]) for c in order if (pid, c) in result.timelines]
        if not runs:
            continue
        height = 2.3 * len(runs) + 0.2
        fig = Figure(figsize=(9.0, height))  # fixed margins: a layout engine would triple the drawing time
        axes = fig.subplots(2 * len(runs), 1, gridspec_kw={"height_ratios": [1.3, 1.0] * len(runs)})
        fig.subplots_adjust(left=0.07, right=0.99, top=1 - 0.3 / height, bottom=0.45 / height, hspace=0.6)
        for k, (condition, timeline) in enumerate(runs):
            cond = protocol.get("conditions", {}).get(condition, {})
            timeline_plot(axes[2 * k : 2 * k + 2], timeline, limits=cond, xlabel=k == len(runs) - 1,
                          title=f"{k + 1}. {plots.CONDITION_LABELS.get(condition, condition)}")
        figures.append(_save(fig, f"timelines/{pid}", f"{pid}: runs in run order", out, svg=False, dpi=90, tight=False))
    return figures


def make_figures(result: Analysis, out: Path) -> list[FigureFile]:
    """Draw and save the report's figures (PNG and SVG) into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    study, conditions = result.study, result.conditions
    figures = []

    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    plots.ratings_bar_chart(fig.subplots(), result.tables["ratings_summary"], conditions=conditions,
                            scale=tuple(study.protocol["questionnaire"]["scale"]))
    figures.append(_save(fig, "ratings", "Questionnaire ratings (mean and standard deviation; \u2020 inverted)", out))
    if not result.tables["ratings_per_participant"].empty:
        figures.append(_ratings_participants_figure(result, out))

    fig = Figure(figsize=(10.0, 5.6), layout="constrained")
    axes = fig.subplots(2, 3).ravel()
    metrics = result.tables["task_metrics_per_run"]
    for ax, key in zip(axes, PLOTTED_METRICS, strict=True):
        info = METRICS[key]
        plots.task_metric_plot(ax, metrics, key, conditions=conditions, label=info.label, unit=info.unit)
    figures.append(_save(fig, "task_metrics", "Task metrics per condition (one point per participant)", out))

    fig = Figure(figsize=(4.4 * len(conditions) + 0.8, 3.2), layout="constrained")
    axes = fig.subplots(1, len(conditions), squeeze=False)[0]
    colors = plots.participant_colors(study.participant_ids)
    for ax, condition in zip(axes, conditions, strict=True):
        traces = {pid: tr.odom for (pid, c), tr in result.traces.items() if c == condition}
        plots.trajectory_panel(ax, result.room, traces, title=plots.CONDITION_LABELS.get(condition, condition),
                               colors=colors, legend=False)
    handles = [Line2D([], [], color=colors[pid], label=pid.removeprefix("sub-")) for pid in study.participant_ids]
    fig.legend(handles=handles, loc="outside right upper", fontsize=8, title="participant", title_fontsize=8)
    figures.append(_save(fig, "trajectories", "Trajectories over the room map (one line per participant)", out))

    if result.classification is not None:
        fig = Figure(figsize=(4.8, 4.2), layout="constrained")
        c = result.classification
        plots.confusion_matrix_plot(fig.subplots(), c.confusion, c.labels,
                                    title=f"{c.method}, summed over {len(c.per_participant)} participant"
                                    + ("" if len(c.per_participant) == 1 else "s"))
        figures.append(_save(fig, "confusion", "Aggregated confusion matrix", out))
    figures += _timeline_figures(result, out)
    return figures


def build_report(
    data_dir: Path | str, out_dir: Path | str | None = None, *, evaluate: bool = True, include_withdrawn: bool = False
) -> Path:
    """Analyse the study in ``data_dir`` and write the report.

    Parameters
    ----------
    data_dir : path
        The study folder.
    out_dir : path, optional
        Where to write (default :func:`default_out_dir`). Files of an earlier
        report there are replaced; nothing else is touched.
    evaluate : bool
        Re-evaluate the recorded calibration windows offline (default), or only
        read the calibration reports (see
        :func:`analysis.classification.summarize_classification`).
    include_withdrawn : bool
        Analyse withdrawn participants too (by default they are left out).

    Returns
    -------
    Path
        The HTML report (``out_dir/report.html``); beside it ``figures/`` and ``tables/``.
    """
    from analysis.html import render_report

    study = load_study(data_dir, include_withdrawn=include_withdrawn)
    out = Path(out_dir) if out_dir is not None else default_out_dir(data_dir)
    (out / "tables").mkdir(parents=True, exist_ok=True)
    result = analyze(study, evaluate=evaluate)
    for name, table in result.tables.items():
        table.to_csv(out / "tables" / f"{name}.csv", index=False)
    figures = make_figures(result, out / "figures")
    html_path = out / "report.html"
    tmp = html_path.with_suffix(".html.tmp")
    tmp.write_text(render_report(result, figures), encoding="utf-8")
    tmp.replace(html_path)
    log.info("report written to %s", html_path)
    return html_path
