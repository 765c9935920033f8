"""What an analysis computed: shared by the report writer (:mod:`analysis.report`) and its HTML (:mod:`analysis.html`).

:class:`Analysis` holds every table and test result of one study;
:class:`FigureFile` one saved figure. Both sit below the modules that make and
render them, so neither of those imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import pandas as pd

from analysis.classification import ClassificationSummary
from analysis.loading import Study
from analysis.statistics import FriedmanResult, WilcoxonResult, min_holm_p
from analysis.task_metrics import Trace
from analysis.timelines import Timeline

__all__ = ["Analysis", "FigureFile"]


@dataclass
class Analysis:
    """Everything the report shows, computed from one study.

    Attributes
    ----------
    study : Study
    conditions : list of str
        The conditions in the paper's order (voice, joystick, tactile).
    tables : dict of str to DataFrame
        Name (the CSV's stem) -> table.
    friedman, wilcoxon : dict of str to list
        Test results per family: ``"ratings"`` and ``"task"``.
    traces : dict
        (participant, condition) -> room-frame odometry and commands.
    classification : ClassificationSummary or None
    n_complete : int
        Participants with ratings in every condition (the n of the rating tests).
    position_friedman : list of FriedmanResult
        Order (position) effect per metric: run position as the factor.
    timelines : dict
        (participant, condition) -> :class:`~analysis.timelines.Timeline`.
    """

    study: Study
    conditions: list[str]
    tables: dict[str, pd.DataFrame]
    friedman: dict[str, list[FriedmanResult]]
    wilcoxon: dict[str, list[WilcoxonResult]]
    traces: dict[tuple[str, str], Trace]
    classification: ClassificationSummary | None
    n_complete: int
    position_friedman: list[FriedmanResult] = field(default_factory=list)
    timelines: dict[tuple[str, str], Timeline] = field(default_factory=dict)
    room: object = None
    generated: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat(timespec="seconds"))

    @property
    def min_holm_p(self) -> float:
        """Smallest Holm-adjusted Wilcoxon p reachable with ``n_complete`` participants."""
        return min_holm_p(self.n_complete, n_pairs=len(self.conditions) * (len(self.conditions) - 1) // 2)


@dataclass(frozen=True)
class FigureFile:
    """A saved figure: its PNG bytes (for embedding) and the files written."""

    name: str
    title: str
    png: bytes
    paths: tuple[Path, ...]
