"""Per-run timelines: commanded and measured speed, emitted intents, phases, e-stops and faults over time.

:func:`run_timeline` collects one run's series from its trajectory table (or,
without one, its bag trace) and its event log, in seconds since the trial
started; :func:`timeline_plot` draws it on two axes (linear and angular
speed) that share the time axis. The report folds one figure per participant
(their runs in run order) into a collapsible section.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import pandas as pd
from matplotlib.axes import Axes

from analysis.loading import ConditionRun

__all__ = ["INTENT_COLORS", "Timeline", "run_timeline", "timeline_plot"]

INTENT_COLORS: dict[str, str] = {
    "turn_left": "#0072b2", "turn_right": "#e69f00", "speed_up": "#009e73", "stop": "#d55e00", "neutral": "#bbbbbb",
}
"""One colour per intent (Okabe-Ito, as on the experimenter console)."""


@dataclass(frozen=True)
class Timeline:
    """One run's time series, t in s since ``trial_start``.

    Attributes
    ----------
    speeds : DataFrame
        t, cmd_linear, cmd_angular (what left the safety gate), linear,
        angular (measured), at the control rate.
    intents : DataFrame
        t, intent: each change of the emitted tactile intent, or each
        recognised voice command.
    phases, estops, faults : list of (float, str)
        Phase marks (name), e-stops and other safety stops (reason), faults (reason).
    end_reason : str or None
    """

    participant_id: str
    condition: str
    speeds: pd.DataFrame
    intents: pd.DataFrame
    phases: list[tuple[float, str]] = field(default_factory=list)
    estops: list[tuple[float, str]] = field(default_factory=list)
    faults: list[tuple[float, str]] = field(default_factory=list)
    end_reason: str | None = None

    @property
    def duration(self) -> float:
        """Last time of the run, s."""
        return float(self.speeds["t"].max()) if len(self.speeds) else 0.0


_STOP_REASONS = ("estop", "watchdog", "grip_released", "sensor_silent")


def run_timeline(run: ConditionRun, trace: Any = None) -> Timeline:
    """The timeline of one run.

    Parameters
    ----------
    run : ConditionRun
    trace : analysis.task_metrics.Trace, optional
        Used for the speeds when the run has no trajectory table.
    """
    events = run.events
    start = next(
        (e["t_mono"] for e in events if e.get("kind") == "trial_start"), events[0]["t_mono"] if events else 0.0
    )
    if run.trajectory is not None:
        tr = run.trajectory
        speeds = pd.DataFrame({"t": tr["t"].astype(float) - float(start),
                               "cmd_linear": tr["cmd_linear"], "cmd_angular": tr["cmd_angular"],
                               "linear": tr["linear"], "angular": tr["angular"]})
    elif trace is not None:
        t0 = float(trace.cmd["t"].iloc[0]) if len(trace.cmd) else 0.0
        cmd = trace.cmd.assign(t=trace.cmd["t"] - t0)
        odom = trace.odom.assign(t=trace.odom["t"] - t0)
        speeds = pd.merge_asof(cmd.rename(columns={"linear": "cmd_linear", "angular": "cmd_angular"}).sort_values("t"),
                               odom[["t", "linear", "angular"]].sort_values("t"), on="t")
    else:
        speeds = pd.DataFrame(columns=["t", "cmd_linear", "cmd_angular", "linear", "angular"])

    def rel(e: Mapping[str, Any]) -> float:
        return float(e["t_mono"]) - float(start)

    intents, last = [], None
    for e in events:
        if e.get("kind") == "intent" and e.get("intent") != last:
            last = e.get("intent")
            intents.append((rel(e), str(last)))
        elif e.get("kind") == "voice_heard" and e.get("command"):
            intents.append((rel(e), str(e["command"])))
    phases = [(rel(e), str(e.get("name"))) for e in events if e.get("kind") == "phase"]
    estops = [(rel(e), str(e.get("reason"))) for e in events
              if e.get("kind") == "safety" and str(e.get("reason")) in _STOP_REASONS]
    faults = [(rel(e), str(e.get("reason"))) for e in events if e.get("kind") == "fault"]
    return Timeline(run.participant_id, run.condition, speeds.reset_index(drop=True),
                    pd.DataFrame(intents, columns=["t", "intent"]), phases, estops, faults, run.end_reason)


def _marks(ax: Axes, timeline: Timeline, *, labels: bool) -> None:
    for t, name in timeline.phases:
        ax.axvline(t, color="#555555", linestyle="--", linewidth=0.7)
        if labels:
            ax.annotate(name.replace("_", " "), (t, 1.0), xycoords=("data", "axes fraction"), rotation=90,
                        fontsize=6, va="top", ha="right", color="#555555")
    for t, _ in timeline.estops:
        ax.axvline(t, color="#c62828", linewidth=1.4)
    for t, _ in timeline.faults:
        ax.axvline(t, color="black", linestyle=":", linewidth=1.2)


def _intent_band(ax: Axes, timeline: Timeline, end: float) -> None:
    """Emitted intents as coloured spans along the top of ``ax`` (voice commands as ticks)."""
    rows = list(timeline.intents.itertuples(index=False))
    spans = timeline.condition != "voice"
    for k, (t, intent) in enumerate(rows):
        color = INTENT_COLORS.get(intent, "#999999")
        if spans:
            t1 = rows[k + 1][0] if k + 1 < len(rows) else end
            if intent != "neutral":
                ax.axvspan(t, t1, ymin=0.9, ymax=1.0, color=color, linewidth=0)
        else:
            ax.axvline(t, ymin=0.85, ymax=1.0, color=color, linewidth=1.6)


def timeline_plot(axes: Sequence[Axes], timeline: Timeline, *, limits: Mapping[str, float] | None = None,
                  title: str = "", xlabel: bool = True) -> Sequence[Axes]:
    """Draw a run: ``axes[0]`` linear speed (m/s) with the intents, ``axes[1]`` yaw rate (rad/s).

    Commanded speed is a step line, measured speed a thin line; phases are
    dashed grey lines, e-stops and other safety stops red, faults dotted black.
    ``limits`` (``max_linear``, ``max_angular``) fixes the y ranges.
    """
    top, bottom = axes
    s = timeline.speeds
    end = max(timeline.duration, 1.0)
    for ax, cmd, measured, unit, key in ((top, "cmd_linear", "linear", "m/s", "max_linear"),
                                         (bottom, "cmd_angular", "angular", "rad/s", "max_angular")):
        ax.step(s["t"], s[cmd].astype(float), where="post", color="#1f77b4", linewidth=1.0, label="commanded")
        ax.plot(s["t"], s[measured].astype(float), color="#ff7f0e", linewidth=0.7, alpha=0.9, label="measured")
        ax.set_ylabel(unit, fontsize=7)
        ax.tick_params(labelsize=7)
        ax.set_xlim(0, end)
        if limits and key in limits:
            lim = float(limits[key]) * 1.15
            ax.set_ylim(-0.05 * lim if key == "max_linear" else -lim, lim)
        ax.grid(alpha=0.25)
    _intent_band(top, timeline, end)
    _marks(top, timeline, labels=True)
    _marks(bottom, timeline, labels=False)
    end_text = f", ended: {timeline.end_reason}" if timeline.end_reason else ", unfinished"
    top.set_title(title + end_text, fontsize=8, loc="left")
    if xlabel:
        bottom.set_xlabel("time since trial start (s)", fontsize=7)
    top.legend(fontsize=6, loc="upper left", ncols=2, frameon=False, bbox_to_anchor=(0.0, 0.88))
    return axes
