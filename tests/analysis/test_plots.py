"""Render every plot with Agg and check what was drawn."""

from __future__ import annotations

import io

import numpy as np
import pytest
from matplotlib.container import BarContainer
from matplotlib.figure import Figure

from analysis import plots
from analysis.loading import load_study
from analysis.ratings import DAGGER, summarize_ratings
from analysis.task_metrics import load_traces, task_metrics
from interfaces.stretch.room import Room


@pytest.fixture(scope="module")
def study(study_dir):
    return load_study(study_dir)


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    data = buf.getvalue()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    return data


def test_ratings_bar_chart_paper_layout(study):
    summary = summarize_ratings(study.ratings, study.protocol, plots.PAPER_ORDER)
    fig = Figure()
    ax = plots.ratings_bar_chart(fig.subplots(), summary)
    bars = [c for c in ax.containers if isinstance(c, BarContainer)]
    assert len(bars) == 3 and all(len(b) == 6 for b in bars)  # three systems x six metrics
    # legend in the paper's order
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["Voice", "Joystick", "Tac-Nav"]
    # bar heights are the inverted means: mental, voice = 4.5 (see test_ratings)
    assert bars[0][0].get_height() == pytest.approx(4.5)
    assert bars[2][0].get_height() == pytest.approx(8.5)
    # bars of one system share the paper's colour, systems differ
    colours = [tuple(b[0].get_facecolor()) for b in bars]
    assert len(set(colours)) == 3
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels[0] == f"Mental demand{DAGGER}" and labels[3] == "Performance"
    assert sum(DAGGER in label for label in labels) == 4
    # error bars drawn (one line collection per system)
    assert sum(1 for c in ax.collections if c.get_segments()) >= 3
    _png(fig)


def test_task_metric_plot(study):
    room = Room.from_mapping(study.protocol)
    metrics = task_metrics(study, room)
    fig = Figure()
    ax = plots.task_metric_plot(fig.subplots(), metrics, "time_total_s", label="Completion time", unit="s")
    points = [c for c in ax.collections if len(c.get_offsets())]
    assert [len(c.get_offsets()) for c in points] == [4, 4, 4]  # one point per participant and condition
    assert [t.get_text() for t in ax.get_xticklabels()] == ["Voice", "Joystick", "Tac-Nav"]
    assert ax.get_title() == "Completion time"
    _png(fig)


def test_task_metric_plot_without_a_finished_run(study):
    room = Room.from_mapping(study.protocol)
    empty = task_metrics(study, room).iloc[:0]
    fig = Figure()
    ax = plots.task_metric_plot(fig.subplots(), empty, "time_total_s", label="Completion time", unit="s")
    assert [t.get_text() for t in ax.texts] == ["no finished run"] and ax.get_title() == "Completion time"
    _png(fig)


def test_trajectory_panels(study):
    room = Room.from_mapping(study.protocol)
    traces = load_traces(study, room)
    fig = Figure(figsize=(12, 3))
    colors = plots.participant_colors(study.participant_ids)
    for ax, condition in zip(fig.subplots(1, 3), plots.PAPER_ORDER, strict=True):
        per = {pid: t.odom for (pid, c), t in traces.items() if c == condition}
        plots.trajectory_panel(ax, room, per, title=condition, colors=colors)
        lines = ax.get_lines()
        assert len(lines) == 4  # one per participant
        assert lines[0].get_color() == colors["sub-P01"]
        # three obstacles and the room outline drawn as rectangles
        assert len([p for p in ax.patches if type(p).__name__ == "Rectangle"]) == 1 + len(room.obstacles)
        assert ax.get_aspect() == 1.0
        x0, y0 = lines[0].get_xydata()[0]
        assert (x0, y0) == (pytest.approx(6.2), pytest.approx(1.0))
    _png(fig)


def test_confusion_matrix_plot():
    counts = np.array([[8, 2, 0], [1, 9, 0], [0, 0, 0]])
    fig = Figure()
    ax = plots.confusion_matrix_plot(fig.subplots(), counts, ["a", "b_c", "d"], title="t")
    texts = [t.get_text() for t in ax.texts]
    assert len(texts) == 9
    assert texts[0] == "8\n80%" and texts[4] == "9\n90%" and texts[8] == "0\n0%"  # empty row: no division by zero
    assert [t.get_text() for t in ax.get_yticklabels()] == ["a", "b c", "d"]
    _png(fig)


def test_ordered_conditions():
    ordered = plots.ordered_conditions(["tactile", "joystick", "walker", "voice"])
    assert ordered == ["voice", "joystick", "tactile", "walker"]


def test_plots_never_use_pyplot():
    import sys

    assert "matplotlib.pyplot" not in sys.modules or not __import__("matplotlib.pyplot").pyplot.get_fignums()
