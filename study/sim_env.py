"""The simulated environment: a simulated participant, the ``sim`` robot, no screens.

Used by ``tacnav demo`` and by ``tacnav session --simulate-participant``. Time
is simulated (a :class:`~interfaces.clock.ManualClock` per trial, advanced by
the trial loop), so a study runs faster than real time; ``pace=k`` slows it
to ``k`` times real time (for a dry run one can watch, or a test that kills
the process mid-trial). The real device code runs behind the simulation: the
tactile decoder, output filter and controller; the joystick controller
reading an SDL virtual joystick through pygame; the voice controller's
command handler.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from interfaces.clock import Clock, ManualClock, MonotonicClock
from interfaces.events import EventSink
from study.calibration import CalibrationResult, HeadlessCalibrationUI, run_calibration
from study.controllers import controller_kind
from study.devices import SimRequest, TrialParts
from study.participant_sim import SimulatedParticipant
from study.registry import StudyFolder
from study.sim_ratings import SECONDS_PER_PAIR, SECONDS_PER_RATING, answer_pairs, answer_questionnaire
from study.tlx_pairs import PairChoice

__all__ = ["SimEnvironment"]

log = logging.getLogger(__name__)


class SimEnvironment:
    """Everything simulated, for one participant.

    Parameters
    ----------
    protocol : study.protocol.Protocol
    participant : SimulatedParticipant
    pace : float or None
        None: as fast as possible; ``k``: ``k`` times faster than real time.
    unplug : (float, float) or None
        Simulate the tactile sensor unplugged between these trial times, s.
    dry_run : bool
        A dry run of a session (``tacnav session --simulate-participant``),
        not the demo's simulated study.
    """

    simulated = True
    auto_phases = True

    def __init__(
        self,
        protocol: Any,
        participant: SimulatedParticipant,
        *,
        pace: float | None = None,
        unplug: tuple[float, float] | None = None,
        dry_run: bool = False,
    ) -> None:
        self.protocol = protocol
        self.dry_run = dry_run
        self.participant = participant
        self.pace = pace
        self.unplug = unplug
        self._session_clock = MonotonicClock()  # the session log: the process's monotonic clock
        self.last_outcomes: dict[str, Any] = {}

    def session_clock(self) -> Clock:
        return self._session_clock

    def calibrate(self, pid: str, study: StudyFolder, paths: dict[str, Path], sink: EventSink) -> CalibrationResult:
        spec = self.protocol.calibration
        ui = HeadlessCalibrationUI(decide=self.participant.calibration_decision)
        return run_calibration(
            lambda intents: self.participant.calibration_source(spec, intents),
            spec,
            ui,
            paths,
            simulated=True,
            dry_run=self.dry_run,
            events=sink,
            random_state=self.participant.index,
        )

    def brief(self, condition: str, index: int, total: int) -> None:
        log.debug("briefing %s (%d of %d)", condition, index, total)

    def trial_clock(self) -> Clock:
        """A new simulated clock per trial, advanced by the trial loop."""
        return ManualClock()

    def trial(self, condition: str, clock: Clock, sink: EventSink, calibration: CalibrationResult) -> TrialParts:
        """The sim robot and the condition's controller driven by the simulated participant."""
        from interfaces.stretch import open_robot_link

        link = open_robot_link("sim", protocol=self.protocol.raw, condition=condition, clock=clock, events=sink)
        kind = controller_kind(self.protocol.condition(condition)["controller"])
        return kind.simulated(SimRequest(self.protocol, condition, clock, link, sink, calibration,
                                         participant=self.participant, unplug=self.unplug))

    def _take(self, seconds: float) -> None:
        """With a pace, spend ``seconds`` of simulated answering time (in real time / pace)."""
        if self.pace:
            time.sleep(seconds / self.pace)

    def questionnaire(self, condition: str, outcome: Mapping[str, Any]) -> dict[str, int]:
        q = self.protocol.questionnaire
        self._take(SECONDS_PER_RATING * len(q.items))
        return answer_questionnaire(q.items, q.scale, condition, outcome, self.participant, step=q.step)

    def tlx_pairs(self, condition: str, pairs: Sequence[tuple[str, str]]) -> list[PairChoice]:
        self._take(SECONDS_PER_PAIR * len(pairs))
        return answer_pairs(pairs, self.protocol.questionnaire.tlx_subscales, condition, self.participant)

    def interview(self) -> str:
        return "simulated participant: no interview (data is simulated)"
