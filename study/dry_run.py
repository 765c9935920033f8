"""Dry runs of the real path: a scripted experimenter, a simulated participant, and cues for the fake skin.

``tacnav session --dry-run`` on a real link and a sensor port (``tacnav
fake-stretch``, ``tacnav fake-skin``) runs the live environment
(:class:`~study.live_env.LiveEnvironment`: the robot link, the serial sensor,
the pygame screens); :class:`DryRunEnvironment` lets each person in it be
stood in for:

* **The experimenter** (``--experimenter FILE``) is an :class:`ExperimenterScript`:
  what is typed at the terminal's prompts (Enter for the tare and each
  briefing, a line of interview notes), the keys pressed on the calibration
  accept screen, and console keys at set times of each trial. Keys become
  pygame key events posted to the screens' own queue, so the screens' real
  key handling runs. Without it, a person types and presses them.
* **The participant** (``--simulate-participant``) is the demo's
  :class:`~study.participant_sim.SimulatedParticipant`: it moves an SDL
  virtual joystick (the real joystick controller reads it through pygame),
  says its voice commands as text into the real voice controller (no
  microphone or recogniser, so no voice enrolment), and answers the
  questionnaire by key presses on the real questionnaire window. Its hand on
  the tactile skin is ``tacnav fake-skin`` in a process of its own, on the
  port given to ``--sensor``.
* **Cues** (``--prompt-cues FILE``) tell that fake skin what the screens show:
  each calibration prompt, the calibration's end, and each trial's start and
  end, as lines of :func:`interfaces.tactile.fake_hand.format_cue` that
  ``tacnav fake-skin --follow-prompts FILE`` reads.

The command line takes ``--experimenter`` and ``--prompt-cues`` only with
``--dry-run`` (a simulated participant is a dry run by itself), which marks
the data as a dry run: a real session never takes its keys from a script.

Experimenter script (TOML), every key optional::

    [terminal]
    answer = ""                  # typed at every terminal prompt (Enter)
    interview = "dry run"        # the interview notes (one line)

    [calibration]
    keys = ["a"]                 # pressed on the accept screen: a accepts

    [console]                    # [seconds after the trial started, key]
    default = [[10.0, "t"], [12.0, "b"], [15.0, "r"]]
    tactile = [[14.0, "t"], [15.0, "b"], [16.0, "r"]]   # per condition

Key names are pygame's (``t``, ``space``, ``escape``, ``return``).
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from interfaces.clock import Clock
from interfaces.compat import tomllib
from interfaces.events import EventSink
from study.calibration import CalibrationResult
from study.controllers import controller_kind
from study.devices import SimRequest, TrialParts
from study.errors import StudyError
from study.live import ConsoleEvent, LiveSnapshot
from study.live_env import ConsoleWindow, LiveEnvironment, with_console
from study.sim.actors import ActingParticipant

__all__ = ["CueWriter", "DryRunEnvironment", "ExperimenterScript", "ScriptedConsole", "post_keys"]

log = logging.getLogger(__name__)

_TABLES: dict[str, tuple[str, ...]] = {"terminal": ("answer", "interview"), "calibration": ("keys",), "console": ()}


def _key_code(name: str, where: str) -> int:
    import pygame

    try:
        with warnings.catch_warnings():  # SDL looks key names up without pygame.init(); only pygame warns
            warnings.simplefilter("ignore")
            return int(pygame.key.key_code(name))
    except ValueError:
        raise ValueError(f"{where}: {name!r} is not a pygame key name (e.g. 't', 'space', 'escape')") from None


def post_keys(names: Sequence[str]) -> None:
    """Post a KEYDOWN (and KEYUP) per key name to pygame's queue, as a keyboard would."""
    import pygame

    for name in names:
        code = _key_code(name, "key")
        text = name if len(name) == 1 else ""
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=code, mod=0, unicode=text, scancode=0))
        pygame.event.post(pygame.event.Event(pygame.KEYUP, key=code, mod=0, unicode=text, scancode=0))


def _timed_keys(value: Any, where: str) -> tuple[tuple[float, str], ...]:
    if not isinstance(value, list):
        raise ValueError(f"{where}: expected a list of [seconds, key] pairs, got {value!r}")
    out: list[tuple[float, str]] = []
    for pair in value:
        ok = isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], int | float) and isinstance(pair[1], str)
        if not ok or not (math.isfinite(pair[0]) and pair[0] >= 0):
            raise ValueError(f"{where}: expected [seconds >= 0, key name], got {pair!r}")
        _key_code(pair[1], where)
        out.append((float(pair[0]), pair[1]))
    return tuple(sorted(out))


@dataclass(frozen=True)
class ExperimenterScript:
    """The experimenter's part of a dry run (format in the module docstring).

    Attributes
    ----------
    answer : str
        Typed at every terminal prompt.
    interview : str
        The interview notes.
    calibration_keys : tuple of str
        Pressed on the calibration accept screen, each time it shows.
    console : mapping of str to tuple of (float, str)
        Condition (or ``"default"``) -> console keys at trial times, s.
    """

    answer: str = ""
    interview: str = "dry run: scripted experimenter, no interview"
    calibration_keys: tuple[str, ...] = ("a",)
    console: Mapping[str, tuple[tuple[float, str], ...]] = field(default_factory=dict)

    @classmethod
    def load(cls, path: str | Path) -> ExperimenterScript:
        """Read and check a script file.

        Raises
        ------
        ValueError
            Naming the file, the table and the key or value that is wrong.
        """
        try:
            data = tomllib.loads(Path(path).read_text())
        except OSError as exc:
            raise ValueError(f"cannot read the experimenter script {str(path)!r}: {exc.strerror or exc}") from exc
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"experimenter script {str(path)!r} is not TOML: {exc}") from exc
        return cls.from_mapping(data, str(path))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "<experimenter>") -> ExperimenterScript:
        """The script from its tables (see :meth:`load`)."""
        for table, value in data.items():
            if table not in _TABLES or not isinstance(value, Mapping):
                raise ValueError(f"{source}: unknown or malformed table [{table}]; expected tables {sorted(_TABLES)}")
            unknown = sorted(set(value) - set(_TABLES[table])) if _TABLES[table] else []
            if unknown:
                raise ValueError(f"{source}: unknown key {unknown[0]!r} in [{table}]; expected {list(_TABLES[table])}")
        terminal = data.get("terminal", {})
        for key in ("answer", "interview"):
            if not isinstance(terminal.get(key, ""), str):
                raise ValueError(f"{source}: [terminal] {key} must be a string, got {terminal[key]!r}")
        keys = data.get("calibration", {}).get("keys", ["a"])
        if not (isinstance(keys, list) and all(isinstance(k, str) for k in keys)):
            raise ValueError(f"{source}: [calibration] keys must be a list of key names, got {keys!r}")
        for key in keys:
            _key_code(key, f"{source}: [calibration] keys")
        console = {name: _timed_keys(value, f"{source}: [console] {name}")
                   for name, value in data.get("console", {}).items()}
        defaults = cls()
        return cls(
            answer=terminal.get("answer", defaults.answer),
            interview=terminal.get("interview", defaults.interview),
            calibration_keys=tuple(keys),
            console=console,
        )

    def keys_for(self, condition: str) -> tuple[tuple[float, str], ...]:
        """The console keys of ``condition``'s trial (its own, or the default)."""
        return self.console.get(condition, self.console.get("default", ()))

    def ask(self, prompt: str) -> str:
        """What the experimenter types at a terminal prompt (logged, as the terminal would show it)."""
        answer = self.interview if prompt.startswith("Interview notes") else self.answer
        log.info("terminal: %s -> %r (scripted experimenter)", prompt.strip(), answer)
        print(f"{prompt.rstrip()} {answer}  [scripted experimenter]", flush=True)
        return answer


class CueWriter:
    """Appends cue lines for ``tacnav fake-skin --follow-prompts`` (flushed per line)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._last: tuple[Any, ...] | None = None

    def __call__(self, cue: str, **fields: Any) -> None:
        from interfaces.tactile.fake_hand import format_cue

        with self.path.open("a") as f:
            f.write(format_cue(cue, **fields))

    def prompt(self, intent: str, stage: str, seconds_left: float, sample: int) -> None:
        """A calibration prompt, written when the stage or the sample changes."""
        key = (intent, stage, sample)
        if key != self._last:
            self._last = key
            self("prompt", intent=intent, stage=stage, seconds_left=round(float(seconds_left), 3), sample=sample)


class ScriptedConsole:
    """The real console, with the script's keys posted at their trial times."""

    def __init__(self, console: ConsoleWindow, keys: Sequence[tuple[float, str]]) -> None:
        self.console = console
        self._keys = list(keys)

    def update(self, snapshot: LiveSnapshot) -> Sequence[ConsoleEvent]:
        events = self.console.update(snapshot)  # opens the window first, so the keys land in its queue
        due = [key for t, key in self._keys if t <= snapshot.elapsed_s]
        if due:
            self._keys = self._keys[len(due):]
            log.info("console keys at %.1f s: %s (scripted experimenter)", snapshot.elapsed_s, due)
            post_keys(due)
        return events

    def close(self) -> None:
        self.console.close()


class _ScriptedCalibrationScreen:
    """The real calibration screen: prompts mirrored to the cue file; the accept keys posted."""

    def __init__(self, screen: Any, keys: Sequence[str], cues: CueWriter | None) -> None:
        self.screen, self.keys, self.cues = screen, list(keys), cues

    def __enter__(self) -> _ScriptedCalibrationScreen:
        self.screen.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.cues is not None:
            self.cues("calibration_end")
        self.screen.__exit__(*exc)

    def show_prompt(self, intent: str, **kwargs: Any) -> list[str]:
        if self.cues is not None:
            self.cues.prompt(str(intent), kwargs["stage"], kwargs["seconds_left"], kwargs["sample"])
        return list(self.screen.show_prompt(intent, **kwargs))

    def ask_accept(self, cv_accuracy: float, confusion: Any, **kwargs: Any) -> Any:
        if self.keys:
            log.info("calibration accept screen: pressing %s (scripted experimenter)", self.keys)
            post_keys(self.keys)  # the screen's window is open (it showed the prompts)
        return self.screen.ask_accept(cv_accuracy, confusion, **kwargs)


class DryRunEnvironment(LiveEnvironment):
    """The live environment with the experimenter scripted and / or the participant simulated.

    Parameters
    ----------
    protocol : study.protocol.Protocol
    experimenter : ExperimenterScript, optional
        The scripted experimenter; None: a person at the terminal and the console.
    participant : SimulatedParticipant, optional
        Drives the joystick and voice conditions and answers the questionnaire;
        None: a person does (on the fake skin's ``--keys``, say).
    cues : path, optional
        The cue file for ``tacnav fake-skin --follow-prompts``.
    **live
        ``robot``, ``sensor``, ``domain``, ``fullscreen``, ``dry_run`` of :class:`LiveEnvironment`.
    """

    def __init__(self, protocol: Any, *, experimenter: ExperimenterScript | None = None,
                 participant: Any | None = None, cues: str | Path | None = None, **live: Any) -> None:
        if experimenter is not None:
            live["ask"] = experimenter.ask
        super().__init__(protocol, **live)
        self.experimenter = experimenter
        self.participant = participant
        self.cues = None if cues is None else CueWriter(cues)

    @property
    def simulated_components(self) -> tuple[str, ...]:
        """As the live environment's, plus "participant" when the participant is simulated."""
        return super().simulated_components + (("participant",) if self.participant is not None else ())

    def _calibration_screen(self) -> Any:
        keys = self.experimenter.calibration_keys if self.experimenter is not None else ()
        return _ScriptedCalibrationScreen(super()._calibration_screen(), keys, self.cues)

    def _console(self, condition: str) -> ConsoleWindow:
        console = super()._console(condition)
        if self.experimenter is None:
            return console
        return ScriptedConsole(console, self.experimenter.keys_for(condition))

    def trial(self, condition: str, clock: Clock, sink: EventSink, calibration: CalibrationResult) -> TrialParts:
        kind = self.protocol.condition(condition)["controller"]
        if self.participant is not None and kind != "tactile":  # the tactile hand is a person or tacnav fake-skin
            parts = self._simulated_trial(self.participant, condition, clock, sink, calibration)
        else:
            parts = super().trial(condition, clock, sink, calibration)
        if self.cues is not None:
            self.cues("trial_start", condition=condition)
        done = parts.cleanup
        cues = self.cues

        def cleanup() -> None:
            if cues is not None:
                cues("trial_end", condition=condition)
            if done is not None:
                done()

        parts.cleanup = cleanup
        return parts

    def _simulated_trial(self, participant: ActingParticipant, condition: str, clock: Clock, sink: EventSink,
                         calibration: CalibrationResult) -> TrialParts:
        """The simulated participant on the real link, through the controller's simulated builder.

        Joystick: a virtual SDL joystick (with the real screens: not headless);
        voice: its words as text (no microphone, no recogniser, no enrolment).
        """
        link = self._open_link(condition, sink)
        console = self._console(condition)
        kind = controller_kind(self.protocol.condition(condition)["controller"])
        log.info("%s condition: the simulated participant drives the real controller", condition)
        request = SimRequest(self.protocol, condition, clock, link, sink, calibration, participant=participant,
                             headless=False)
        return with_console(kind.simulated(request), console)

    def questionnaire(self, condition: str, outcome: Mapping[str, Any]) -> dict[str, int]:
        if self.participant is None:
            return super().questionnaire(condition, outcome)
        from study.sim_ratings import answer_questionnaire
        from study.ui.questionnaire import QuestionnaireWindow

        q = self.protocol.questionnaire
        answers = answer_questionnaire(q.items, q.scale, condition, outcome, self.participant)
        keys = [k for value in answers.values() for k in (*str(value), "return")]
        with QuestionnaireWindow.from_spec(q, subtitle=f"Condition: {condition}", fullscreen=self.fullscreen) as window:
            post_keys(keys)  # the window is open: its queue takes the participant's key presses
            ratings = window.run(timeout_s=60.0)
        if ratings != answers:  # the window read other values from the keys than were pressed
            raise StudyError(f"the questionnaire window recorded {ratings} for the key presses of {answers}")
        log.info("questionnaire answered by the simulated participant: %s", ratings)
        return ratings
