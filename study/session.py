"""The session state machine and its persisted model.

::

    registered --calibrate--> calibrating --calibrated--> briefing
    briefing --start_trial--> running --end_trial--> questionnaire   (when = "after_each")
    running --end_trial--> briefing                  (when = "after_all": next condition's trial)
    running --end_trial--> questionnaire             (when = "after_all": after the last trial)
    running --restart--> briefing                    (resume after a crash: condition restarts)
    questionnaire --submit_ratings--> briefing       (after_each: next condition), or
    questionnaire --submit_ratings--> questionnaire  (after_all: the next condition, in run order), or
    questionnaire --submit_ratings--> interview      (every condition rated)
    interview --finish--> done

``when`` is the protocol's ``[questionnaire].when``: ``"after_all"`` (the
paper: the ratings of every condition after all three trials, one
questionnaire per condition in the order the conditions were run) or
``"after_each"`` (each condition rated right after its trial). It is stored in
the model, so a resumed session keeps the timing it started with.

The machine drives a separate :class:`SessionModel` (what is done, what is
next) that is written atomically to ``session.json`` after every transition,
and each transition is logged as a ``state`` event; resuming after a crash is
reading the model back. An event the current state does not allow raises
:class:`~study.errors.SessionStateError` naming both.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from interfaces.compat import StrEnum
from study.errors import SessionStateError, StorageError
from study.protocol import QUESTIONNAIRE_TIMINGS
from study.storage import atomic_write, to_json

__all__ = ["TRANSITIONS", "Session", "SessionModel", "State"]


class State(StrEnum):
    REGISTERED = "registered"
    CALIBRATING = "calibrating"
    BRIEFING = "briefing"
    RUNNING = "running"
    QUESTIONNAIRE = "questionnaire"
    INTERVIEW = "interview"
    DONE = "done"


#: (state, event) -> next state. ``end_trial`` and ``submit_ratings`` go on to
#: whatever is next (:meth:`SessionModel.next_step`): a trial, a questionnaire
#: or the interview.
TRANSITIONS: dict[tuple[State, str], State] = {
    (State.REGISTERED, "calibrate"): State.CALIBRATING,
    (State.CALIBRATING, "calibrated"): State.BRIEFING,
    (State.BRIEFING, "start_trial"): State.RUNNING,
    (State.RUNNING, "end_trial"): State.QUESTIONNAIRE,
    (State.RUNNING, "restart"): State.BRIEFING,
    (State.QUESTIONNAIRE, "submit_ratings"): State.INTERVIEW,
    (State.INTERVIEW, "finish"): State.DONE,
}


@dataclass
class SessionModel:
    """What a session has done and what is next (``session.json``).

    Attributes
    ----------
    participant_id : str
        Bare pseudonymous ID.
    condition_order : list of str
        The counterbalanced order of the conditions.
    state : str
        Current :class:`State` value.
    completed : list of str
        Conditions whose trial is finished and saved, in run order.
    rated : list of str
        Conditions whose ratings are saved, in the order they were rated.
    current : str or None
        The condition being briefed, run or rated.
    questionnaire_when : {"after_all", "after_each"}
        When the conditions are rated (the protocol's ``[questionnaire].when``).
    calibrated : bool
        True once the calibration was accepted and saved.
    restarts : dict of str to int
        How many times each condition was restarted after a crash.
    simulated : bool
        True when any part of the session is simulated (participant, skin,
        robot) or it is a dry run.
    dry_run : bool
        True for ``tacnav session --dry-run`` (and a simulated participant's session).
    provenance : list of dict
        One record per run of the session (the first and each resume): software,
        machine, devices and their preflight, protocol (``study.provenance``).
    """

    participant_id: str
    condition_order: list[str]
    state: str = State.REGISTERED.value
    completed: list[str] = field(default_factory=list)
    rated: list[str] = field(default_factory=list)
    current: str | None = None
    calibrated: bool = False
    restarts: dict[str, int] = field(default_factory=dict)
    simulated: bool = False
    dry_run: bool = False
    provenance: list[dict[str, Any]] = field(default_factory=list)
    questionnaire_when: str = "after_each"

    def __post_init__(self) -> None:
        if self.questionnaire_when not in QUESTIONNAIRE_TIMINGS:
            raise ValueError(
                f"questionnaire_when {self.questionnaire_when!r}: expected one of {list(QUESTIONNAIRE_TIMINGS)}"
            )

    @property
    def remaining(self) -> list[str]:
        """Conditions whose trial is still to run, in order."""
        return [c for c in self.condition_order if c not in self.completed]

    @property
    def unrated(self) -> list[str]:
        """Finished conditions without saved ratings, in run order."""
        return [c for c in self.completed if c not in self.rated]

    def next_step(self) -> tuple[State, str | None]:
        """What follows a finished trial or a saved questionnaire: the state and its condition."""
        if self.unrated and (self.questionnaire_when == "after_each" or not self.remaining):
            return State.QUESTIONNAIRE, self.unrated[0]
        if self.remaining:
            return State.BRIEFING, self.remaining[0]
        return State.INTERVIEW, None

    @classmethod
    def read(cls, path: str | Path) -> SessionModel:
        """Read ``session.json``; a file from before ``rated`` existed (rated after each) is read as such."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
            if "rated" not in data:  # written when "completed" meant trial and ratings saved
                data["rated"] = list(data.get("completed", []))
                if data.get("state") == State.QUESTIONNAIRE.value and data.get("current") not in data["rated"]:
                    data["completed"] = [*data["rated"], data["current"]]
            return cls(**data)
        except FileNotFoundError as exc:
            raise StorageError(f"no session at {str(path)!r}: nothing to resume") from exc
        except (json.JSONDecodeError, TypeError, ValueError) as exc:
            raise StorageError(f"session file {str(path)!r} is not a session model: {exc}") from exc


class Session:
    """A participant's session: the transition table applied to a persisted model.

    Parameters
    ----------
    model : SessionModel
        The model to drive (read back from disk when resuming).
    path : Path
        Where the model is persisted (``sub-<ID>/session.json``).
    sink : callable, optional
        Event sink receiving ``state`` events (``from``, ``to``, ``event``).
    """

    def __init__(self, model: SessionModel, path: str | Path, sink: Callable[..., None] | None = None) -> None:
        self.model = model
        self.path = Path(path)
        self._sink = sink

    @property
    def state(self) -> State:
        return State(self.model.state)

    def allowed(self) -> list[str]:
        """Events allowed in the current state."""
        return [event for (state, event) in TRANSITIONS if state is self.state]

    def send(self, event: str, **fields: Any) -> State:
        """Apply ``event``; persist the model; log a ``state`` event.

        Raises
        ------
        SessionStateError
            If ``event`` is not allowed in the current state.
        """
        key = (self.state, event)
        if key not in TRANSITIONS:
            raise SessionStateError(
                f"event {event!r} is not allowed in state {self.state.value!r} "
                f"(allowed: {self.allowed() or 'none'})"
            )
        target = TRANSITIONS[key]
        m = self.model
        before = m.state
        if event == "calibrated":
            m.calibrated = True
            m.current = m.remaining[0]
        elif event == "restart":
            assert m.current is not None
            m.restarts[m.current] = m.restarts.get(m.current, 0) + 1
        elif event in ("end_trial", "submit_ratings"):
            assert m.current is not None
            (m.completed if event == "end_trial" else m.rated).append(m.current)
            target, m.current = m.next_step()
        m.state = target.value
        self.save()
        if self._sink is not None:
            self._sink(
                "state", **{"from": before, "to": target.value, "event": event, "condition": m.current, **fields}
            )
        return target

    def save(self) -> None:
        """Write the model atomically."""
        atomic_write(self.path, to_json(asdict(self.model)) + "\n")
