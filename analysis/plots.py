"""Plots of the analysis. Each function takes an ``ax``, draws, and returns it.

Nothing here calls ``show()`` or picks a backend; :mod:`analysis.report` makes
the figures (with the Agg backend) and saves them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.patches import Circle, Rectangle
from numpy.typing import ArrayLike

__all__ = [
    "CONDITION_COLORS",
    "CONDITION_LABELS",
    "PAPER_ORDER",
    "confusion_matrix_plot",
    "draw_room",
    "ordered_conditions",
    "participant_colors",
    "ratings_bar_chart",
    "ratings_paired_plot",
    "task_metric_plot",
    "trajectory_panel",
]

PAPER_ORDER: tuple[str, ...] = ("voice", "joystick", "tactile")
"""The paper's order of the systems in Fig. 5 (right)."""
CONDITION_LABELS: dict[str, str] = {"voice": "Voice", "joystick": "Joystick", "tactile": "Tac-Nav"}
CONDITION_COLORS: dict[str, str] = {"voice": "#4daf4a", "joystick": "#e6b422", "tactile": "#d62728"}
"""Green, yellow and red, as in the paper."""
_OTHER_COLORS = ("#377eb8", "#984ea3", "#ff7f00", "#a65628")


def _label(condition: str) -> str:
    return CONDITION_LABELS.get(condition, condition)


def _color(condition: str, i: int) -> str:
    return CONDITION_COLORS.get(condition, _OTHER_COLORS[i % len(_OTHER_COLORS)])


def ordered_conditions(conditions: Sequence[str]) -> list[str]:
    """``conditions`` in the paper's order (voice, joystick, Tac-Nav), others after."""
    known = [c for c in PAPER_ORDER if c in conditions]
    return known + [c for c in conditions if c not in PAPER_ORDER]


def ratings_bar_chart(
    ax: Axes,
    summary: pd.DataFrame,
    *,
    conditions: Sequence[str] = PAPER_ORDER,
    scale: tuple[int, int] = (1, 10),
) -> Axes:
    """Grouped bars of the oriented ratings with standard-deviation error bars.

    Parameters
    ----------
    ax : Axes
    summary : DataFrame
        :func:`analysis.ratings.summarize_ratings` output (item, label, condition, mean, std).
    conditions : sequence of str
        Bar order within each group (default voice, joystick, tactile).
    scale : (int, int)
        The rating scale; the y axis spans 0..high.
    """
    items = list(dict.fromkeys(summary["item"]))
    labels = [summary.loc[summary["item"] == i, "label"].iloc[0] for i in items]
    conditions = [c for c in conditions if c in set(summary["condition"])]
    width = 0.8 / max(len(conditions), 1)
    x = np.arange(len(items))
    for j, condition in enumerate(conditions):
        part = summary[summary["condition"] == condition].set_index("item").reindex(items)
        offset = (j - (len(conditions) - 1) / 2) * width
        ax.bar(
            x + offset,
            part["mean"],
            width,
            yerr=part["std"].fillna(0.0),
            capsize=3,
            color=_color(condition, j),
            edgecolor="black",
            linewidth=0.5,
            label=_label(condition),
            error_kw={"elinewidth": 0.8},
        )
    ax.set_xticks(x, labels, rotation=20, ha="right")
    span = scale[1] - scale[0]
    ax.set_ylim(min(0, scale[0]), scale[1] + max(1, span // 9))
    ax.set_yticks(range(min(0, scale[0]), scale[1] + 1, 2 if span <= 10 else 10 * max(1, span // 50)))
    ax.set_ylabel(f"Score ({scale[0]}-{scale[1]}, higher is better)")
    ax.legend(loc="upper center", ncols=len(conditions), frameon=False, bbox_to_anchor=(0.5, 1.12))
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    return ax


def ratings_paired_plot(
    ax: Axes,
    scored: pd.DataFrame,
    *,
    conditions: Sequence[str] = PAPER_ORDER,
    colors: Mapping[str, Any] | None = None,
    scale: tuple[int, int] = (1, 10),
    title: str = "",
) -> Axes:
    """One metric: every participant's score per condition, joined across conditions, and the mean.

    Parameters
    ----------
    scored : DataFrame
        One metric's rows: participant_id, condition, score (higher is better).
    colors : mapping, optional
        Participant id -> colour (:func:`participant_colors`), the same as in
        the trajectory figure.
    """
    conditions = [c for c in conditions if c in set(scored["condition"])]
    wide = scored.pivot_table(index="participant_id", columns="condition", values="score", aggfunc="first")
    wide = wide.reindex(columns=conditions)
    colors = participant_colors(list(wide.index)) if colors is None else colors
    x = np.arange(len(conditions))
    offsets = np.linspace(-0.12, 0.12, max(len(wide), 1)) if len(wide) > 1 else np.zeros(1)
    for (pid, row), dx in zip(wide.iterrows(), offsets, strict=True):
        ax.plot(x + dx, row.to_numpy(dtype=float), color=colors.get(pid, "grey"), linewidth=0.9, alpha=0.8,
                marker="o", markersize=3.5, markeredgecolor="black", markeredgewidth=0.4)
    means = wide.mean(axis=0).to_numpy(dtype=float)
    ax.hlines(means, x - 0.28, x + 0.28, colors="black", linewidth=2.0, zorder=4)
    ax.set_xticks(x, [_label(c) for c in conditions], fontsize=8)
    ax.set_ylim(scale[0] - 0.05 * (scale[1] - scale[0]), scale[1] + 0.05 * (scale[1] - scale[0]))
    ax.set_xlim(-0.5, len(conditions) - 0.5)
    if title:
        ax.set_title(title, fontsize=9)
    ax.tick_params(axis="y", labelsize=7)
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    return ax


def task_metric_plot(
    ax: Axes,
    metrics: pd.DataFrame,
    metric: str,
    *,
    conditions: Sequence[str] = PAPER_ORDER,
    label: str | None = None,
    unit: str = "",
) -> Axes:
    """Box plot per condition with every participant's value drawn on top (strip).

    Points of one participant are joined across conditions by a thin grey line,
    so within-subject changes are visible.

    Parameters
    ----------
    metrics : DataFrame
        One row per run: participant_id, condition and the ``metric`` column.
    """
    conditions = [c for c in conditions if c in set(metrics["condition"])]
    ax.set_title(label or metric, fontsize=10)
    if not conditions:  # no finished run at all: an empty panel that says so
        ax.text(0.5, 0.5, "no finished run", ha="center", va="center", transform=ax.transAxes, color="grey")
        ax.set_xticks([])
        ax.set_yticks([])
        return ax
    wide = metrics.pivot_table(index="participant_id", columns="condition", values=metric, aggfunc="first")
    wide = wide.reindex(columns=conditions)
    data = [wide[c].dropna().to_numpy(dtype=float) for c in conditions]
    positions = np.arange(len(conditions))
    box = ax.boxplot(data, positions=positions, widths=0.5, patch_artist=True, showfliers=False)
    for j, patch in enumerate(box["boxes"]):
        patch.set_facecolor(_color(conditions[j], j))
        patch.set_alpha(0.35)
    for median in box["medians"]:
        median.set_color("black")
    for _, row in wide.iterrows():
        ax.plot(positions, row.to_numpy(dtype=float), color="grey", linewidth=0.6, alpha=0.6, zorder=2)
    rng = np.random.default_rng(0)
    for j, values in enumerate(data):
        jitter = rng.uniform(-0.08, 0.08, size=values.size)
        ax.scatter(positions[j] + jitter, values, s=18, color=_color(conditions[j], j),
                   edgecolor="black", linewidth=0.5, zorder=3)
    ax.set_xticks(positions, [_label(c) for c in conditions])
    if unit:
        ax.set_ylabel(unit)
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    return ax


def draw_room(ax: Axes, room: Any) -> Axes:
    """The room seen from above: walls, obstacles, start area, table stop.

    ``room`` is an ``interfaces.stretch.room.Room``.
    """
    width, depth = room.size
    ax.add_patch(Rectangle((0, 0), width, depth, fill=False, edgecolor="black", linewidth=1.5))
    for rect in room.obstacles:
        ax.add_patch(Rectangle((rect.x_min, rect.y_min), rect.x_max - rect.x_min, rect.y_max - rect.y_min,
                               facecolor="#bbbbbb", edgecolor="#555555", linewidth=0.8))
    ax.add_patch(Circle((room.start.x, room.start.y), room.start_radius, facecolor="none",
                        edgecolor="#1f77b4", linestyle="--", linewidth=1.0))
    ax.annotate("start", (room.start.x, room.start.y + room.start_radius), ha="center", va="bottom",
                fontsize=8, color="#1f77b4")
    tx, ty = room.table_stop
    ax.add_patch(Circle((tx, ty), room.table_radius, facecolor="none", edgecolor="#9467bd",
                        linestyle="--", linewidth=1.0))
    ax.annotate("table stop", (tx, ty - room.table_radius), ha="center", va="top", fontsize=8, color="#9467bd")
    ax.set_xlim(-0.1, width + 0.1)
    ax.set_ylim(-0.1, depth + 0.1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return ax


def trajectory_panel(
    ax: Axes,
    room: Any,
    traces: Mapping[str, pd.DataFrame],
    *,
    title: str = "",
    colors: Mapping[str, Any] | None = None,
    legend: bool = True,
) -> Axes:
    """One condition's trajectories over the room map, one line per participant.

    Parameters
    ----------
    room : interfaces.stretch.room.Room
    traces : mapping of str to DataFrame
        Participant id -> odometry in the room frame (columns x, y in m).
    colors : mapping of str to color, optional
        Participant id -> line colour (pass :func:`participant_colors` of all
        participants so a participant has one colour in every panel).
    legend : bool
        Draw a legend in the panel (off when the figure has one).
    """
    draw_room(ax, room)
    colors = participant_colors(sorted(traces)) if colors is None else colors
    for pid, odom in sorted(traces.items()):
        ax.plot(odom["x"], odom["y"], color=colors[pid], linewidth=1.0, label=pid.removeprefix("sub-"))
    if title:
        ax.set_title(title, fontsize=10)
    if traces and legend:
        ax.legend(fontsize=7, loc="upper right", ncols=2, frameon=True, framealpha=0.8)
    return ax


def participant_colors(participant_ids: Sequence[str]) -> dict[str, Any]:
    """A distinct colour per participant (tab10, or tab20 beyond ten)."""
    from matplotlib import colormaps

    cmap = colormaps["tab10" if len(participant_ids) <= 10 else "tab20"]
    return {pid: cmap(i % cmap.N) for i, pid in enumerate(participant_ids)}


def confusion_matrix_plot(
    ax: Axes, confusion: ArrayLike, labels: Sequence[str], *, title: str = ""
) -> Axes:
    """A confusion matrix: counts, shaded by the row-normalised rate.

    Parameters
    ----------
    confusion : array_like, shape (k, k)
        Counts, rows true class, columns predicted class.
    labels : sequence of str, length k
    """
    counts = np.asarray(confusion, dtype=float)
    rows = counts.sum(axis=1, keepdims=True)
    rates = np.divide(counts, rows, out=np.zeros_like(counts), where=rows > 0)
    ax.imshow(rates, cmap="Blues", vmin=0.0, vmax=1.0)
    for i in range(counts.shape[0]):
        for j in range(counts.shape[1]):
            ax.text(j, i, f"{int(counts[i, j])}\n{rates[i, j]:.0%}", ha="center", va="center", fontsize=7,
                    color="white" if rates[i, j] > 0.6 else "black")
    ticks = np.arange(len(labels))
    pretty = [str(label).replace("_", " ") for label in labels]
    ax.set_xticks(ticks, pretty, rotation=30, ha="right")
    ax.set_yticks(ticks, pretty)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    if title:
        ax.set_title(title, fontsize=10)
    return ax
