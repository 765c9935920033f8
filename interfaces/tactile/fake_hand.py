"""The simulated hand behind ``tacnav fake-skin``: what it holds, and when.

A hand says which intent it holds at a given moment (``None``: the hand is
off the handle); :class:`GripRenderer` turns that into the skin's pressures
with a participant's grip model (:class:`~interfaces.tactile.skin.GripModel`),
and :mod:`interfaces.tactile.fake_board` into the board's bytes. Three hands:

* :class:`ScriptedHand` follows a :class:`HandScript`, a timed list of
  intents read from a small text file (format below);
* :class:`KeyHand` follows single key presses (one key per intent, held by
  the terminal's auto-repeat; back to neutral when the key is let go);
* :class:`PromptHand` follows the cues a dry-run session writes to a cue file
  (:func:`format_cue`): the calibration screen's prompts, and the start and
  end of each trial (in a tactile trial it plays a script, or holds neutral).

Script format (``--script FILE``), one step per line, ``#`` starts a comment::

    # seconds  intent          times count from the script's start
    0          neutral
    1.5        speed_up
    6          neutral
    9          turn_left
    11         release         # the hand lets go of the handle
    repeat 12                  # optional, last: start again from 0 at 12 s

Intents are ``turn_left``, ``turn_right``, ``speed_up``, ``stop``,
``neutral``, or ``release`` (hand off). Times increase strictly. Before the
first step the hand is off; after the last it keeps the last intent.

Cue file (written by ``tacnav session --dry-run --prompt-cues FILE``): one
JSON object per line, ``{"cue": "prompt", "intent": ..., "stage": "ready" |
"recording" | "rest", "seconds_left": s, "sample": k}``, ``{"cue":
"calibration_end"}``, ``{"cue": "trial_start", "condition": c}`` and
``{"cue": "trial_end", "condition": c}``; each also carries ``t_wall``
(epoch seconds). Appended and flushed line by line, so a reader can tail it.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from interfaces.tactile.skin import GripModel, Hold
from interfaces.types import Intent

__all__ = [
    "HAND_KEYS",
    "RELEASE",
    "CueTail",
    "GripRenderer",
    "Hand",
    "HandScript",
    "KeyHand",
    "PromptHand",
    "ScriptedHand",
    "format_cue",
    "parse_hand_state",
]

log = logging.getLogger(__name__)

RELEASE = "release"  # the script's word for a hand off the handle
#: key -> intent for :class:`KeyHand` (WASD; ``x`` lets go until the next key).
HAND_KEYS: dict[str, Intent | None] = {
    "w": Intent.SPEED_UP,
    "a": Intent.TURN_LEFT,
    "d": Intent.TURN_RIGHT,
    "s": Intent.STOP,
    "x": None,
}


def parse_hand_state(word: str) -> Intent | None:
    """An intent name, or ``"release"`` for a hand off the handle (None).

    Raises
    ------
    ValueError
        Naming the word and what is accepted.
    """
    if word == RELEASE:
        return None
    try:
        return Intent(word)
    except ValueError:
        names = ", ".join([i.value for i in Intent] + [RELEASE])
        raise ValueError(f"{word!r} is not an intent (expected one of {names})") from None


class Hand(Protocol):
    """What a simulated hand holds.

    ``intent(now)`` is the intent held at monotonic time ``now`` (s), None
    when the hand is off the handle. ``script_start`` is when the current
    script run began (s, monotonic), or None outside one: fault injection
    counts from it.
    """

    script_start: float | None

    def intent(self, now: float) -> Intent | None: ...


@dataclass(frozen=True)
class HandScript:
    """A timed list of intents.

    Attributes
    ----------
    steps : tuple of (float, Intent or None)
        Start time (s from the script's start) and intent, in time order.
    repeat_s : float or None
        The script starts again from 0 at this time; None: no repeat.
    """

    steps: tuple[tuple[float, Intent | None], ...]
    repeat_s: float | None = None

    @classmethod
    def parse(cls, text: str, source: str = "<script>") -> HandScript:
        """Parse the script format of the module docstring.

        Raises
        ------
        ValueError
            ``source:line: what is wrong``, for the first bad line.
        """
        steps: list[tuple[float, Intent | None]] = []
        repeat_s: float | None = None
        for number, raw in enumerate(text.splitlines(), start=1):
            words = raw.split("#", 1)[0].split()
            if not words:
                continue
            where = f"{source}:{number}"
            if repeat_s is not None:
                raise ValueError(f"{where}: nothing may follow the 'repeat' line, got {raw.strip()!r}")
            if len(words) != 2:
                raise ValueError(f"{where}: expected 'SECONDS INTENT' or 'repeat SECONDS', got {raw.strip()!r}")
            is_repeat = words[0] == "repeat"
            t = _seconds(words[1] if is_repeat else words[0], where)
            if steps and t <= steps[-1][0]:
                raise ValueError(f"{where}: time {t:g} s is not after the previous step's {steps[-1][0]:g} s")
            if is_repeat:
                repeat_s = t
                continue
            try:
                steps.append((t, parse_hand_state(words[1])))
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
        if not steps:
            raise ValueError(f"{source}: the script has no steps (expected lines of 'SECONDS INTENT')")
        return cls(tuple(steps), repeat_s)

    @classmethod
    def load(cls, path: str | Path) -> HandScript:
        """Read and parse a script file (errors name the file and the line)."""
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise ValueError(f"cannot read the hand script {str(path)!r}: {exc.strerror or exc}") from exc
        return cls.parse(text, str(path))

    def intent_at(self, t: float) -> Intent | None:
        """The intent held ``t`` s after the script's start (None before the first step)."""
        if self.repeat_s is not None and t >= 0:
            t = math.fmod(t, self.repeat_s)
        current: Intent | None = None
        for start, intent in self.steps:
            if start > t:
                break
            current = intent
        return current


def _seconds(word: str, where: str) -> float:
    try:
        value = float(word)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{where}: {word!r} is not a time in seconds (a number >= 0)")
    return value


class ScriptedHand:
    """Plays a :class:`HandScript` from ``start`` (monotonic s) on."""

    def __init__(self, script: HandScript, start: float) -> None:
        self.script = script
        self.script_start: float | None = start

    def intent(self, now: float) -> Intent | None:
        assert self.script_start is not None
        return self.script.intent_at(now - self.script_start)


class KeyHand:
    """One key per intent (:data:`HAND_KEYS`), held while the key repeats.

    A terminal sends no key release, only auto-repeats while a key is held;
    the hand goes back to neutral ``release_s`` after the last one (longer
    than a terminal's usual delay before it starts repeating, 0.25-0.6 s).
    ``x`` lets go of the handle until the next key. The hand starts off the
    handle (so a tare can be recorded first).
    """

    def __init__(self, *, release_s: float = 0.7) -> None:
        self.release_s = float(release_s)
        self.script_start: float | None = None
        self._held: Intent | None = None
        self._until = -math.inf
        self._on_handle = False

    def press(self, key: str, now: float) -> bool:
        """A key arrived at ``now``; False when it is not one of :data:`HAND_KEYS`."""
        key = key.lower()
        if key not in HAND_KEYS:
            return False
        intent = HAND_KEYS[key]
        self._on_handle = intent is not None
        self._held = intent
        self._until = now + self.release_s
        return True

    def intent(self, now: float) -> Intent | None:
        if not self._on_handle:
            return None
        return self._held if now < self._until else Intent.NEUTRAL


def format_cue(cue: str, **fields: Any) -> str:
    """One cue-file line (JSON, newline-terminated) with the wall-clock stamp ``t_wall``."""
    return json.dumps({"cue": cue, **fields, "t_wall": time.time()}, sort_keys=True) + "\n"


class CueTail:
    """Reads the lines appended to a cue file since it was opened (the file may not exist yet).

    Parameters
    ----------
    path : Path
    from_start : bool
        Read what the file already holds too (default: only what is appended
        from now on, so a restarted fake skin does not replay old prompts).
    """

    def __init__(self, path: str | Path, *, from_start: bool = False) -> None:
        self.path = Path(path)
        self._offset = 0 if from_start or not self.path.exists() else self.path.stat().st_size
        self._partial = b""

    def read(self) -> list[dict[str, Any]]:
        """The complete cues appended since the last call (a bad line is logged and skipped)."""
        try:
            fd = os.open(self.path, os.O_RDONLY)
        except FileNotFoundError:
            return []
        try:
            if os.fstat(fd).st_size < self._offset:  # truncated or replaced: start over
                self._offset, self._partial = 0, b""
            data = os.pread(fd, 1 << 16, self._offset)
        finally:
            os.close(fd)
        self._offset += len(data)
        *lines, self._partial = (self._partial + data).split(b"\n")
        cues = []
        for line in lines:
            try:
                cue = json.loads(line)
            except json.JSONDecodeError:
                log.warning("skipping a cue line that is not JSON: %r", line[:80])
                continue
            if isinstance(cue, dict) and isinstance(cue.get("cue"), str):
                cues.append(cue)
        return cues


class PromptHand:
    """Follows a dry-run session's cues: calibration prompts, then each tactile trial.

    During calibration it acts like the simulated participant of the demo
    (``study.participant_sim``): a neutral hold in the countdown, the prompted
    intent from the start of each recording plus a reaction time (normal,
    ``reaction_s`` +- 0.08 s, clipped to [-0.05, 0.4] s: people anticipate
    the count), and in each rest it lets go and takes the handle again. In a
    tactile trial it plays ``script`` from the trial's start (or holds
    neutral without one); in the other conditions and between them it is off
    the handle, as it is before the first prompt (for the tare).

    Parameters
    ----------
    cues : CueTail
    script : HandScript, optional
    rng : Generator
    reaction_s : float
        Mean lag of an intent after its recording starts, s.
    """

    def __init__(self, cues: CueTail, script: HandScript | None, rng: np.random.Generator,
                 *, reaction_s: float = 0.15) -> None:
        self.cues = cues
        self.script = script
        self.reaction_s = float(reaction_s)
        self.script_start: float | None = None
        self._rng = rng
        self._current: Intent | None = None
        self._plan: list[tuple[float, Intent | None]] = []

    def intent(self, now: float) -> Intent | None:
        for cue in self.cues.read():
            self._apply(cue, now)
        while self._plan and self._plan[0][0] <= now:
            self._current = self._plan.pop(0)[1]
        if self.script_start is not None:
            if self.script is None:
                return Intent.NEUTRAL
            return self.script.intent_at(now - self.script_start)
        return self._current

    def _lag(self) -> float:
        return float(np.clip(self._rng.normal(self.reaction_s, 0.08), -0.05, 0.4))

    def _apply(self, cue: Mapping[str, Any], now: float) -> None:
        kind = cue["cue"]
        log.debug("cue %s", cue)
        if kind == "prompt":
            self._prompt(cue, now)
        elif kind == "trial_start":
            self._plan = []
            self._current = None
            self.script_start = now if cue.get("condition") == "tactile" else None
        elif kind in ("trial_end", "calibration_end"):
            self._plan, self._current, self.script_start = [], None, None

    def _prompt(self, cue: Mapping[str, Any], now: float) -> None:
        try:
            intent = Intent(cue["intent"])
            left = max(0.0, float(cue["seconds_left"]))
        except (KeyError, TypeError, ValueError):
            log.warning("skipping a prompt cue without a valid intent and seconds_left: %s", cue)
            return
        stage = cue.get("stage")
        self.script_start = None
        if stage == "recording":  # normally planned at "ready"/"rest"; a missed cue is caught up here
            if self._current is not intent and all(i is not intent for _, i in self._plan):
                self._plan = [(now + max(0.0, self._lag()), intent)]
            return
        if self._current is None and not self._plan:  # off the handle (after the tare): take it
            plan: list[tuple[float, Intent | None]] = [(now, Intent.NEUTRAL)]
        else:  # let go, then take the handle again: a new hand placement per sample
            plan = [(now + 0.05, None), (now + min(0.35, 0.6 * left), Intent.NEUTRAL)]
        if intent is not Intent.NEUTRAL:
            plan.append((max(now + left + self._lag(), plan[-1][0] + 1e-3), intent))
        self._plan = plan


class GripRenderer:
    """Skin pressures (11, 5) for a hand whose intent changes live.

    Each change blends from the previous intent's contact over the grip
    model's rise time (:meth:`GripModel.frame`); taking the handle again
    after letting go is a new hand placement (:meth:`GripModel.draw_hold`),
    as in :meth:`GripModel.stream`. Placements come from ``hold_rng``, the
    sensor noise from ``rng``, so the n-th placement does not depend on how
    many frames came before it (timing on a busy machine).

    Parameters
    ----------
    grip : GripModel
    rng : Generator
        Sensor noise.
    hold_rng : Generator, optional
        Hand placements; default a stream seeded from ``rng``.

    Attributes
    ----------
    hold : Hold
        The current hand placement.
    """

    def __init__(self, grip: GripModel, rng: np.random.Generator, hold_rng: np.random.Generator | None = None) -> None:
        self.grip = grip
        self._rng = rng
        self._hold_rng = hold_rng if hold_rng is not None else np.random.default_rng(int(rng.integers(2**63)))
        self.hold: Hold = grip.draw_hold(self._hold_rng)
        self._current: Intent | None = None
        self._previous: Intent | None = None
        self._onset = -math.inf

    def frame(self, now: float, intent: Intent | None) -> NDArray[np.float64]:
        """The sensed pressures at ``now`` (s) while the hand holds ``intent``."""
        if intent is not self._current:
            if self._current is None and intent is not None:
                self.hold = self.grip.draw_hold(self._hold_rng)
            self._previous, self._current, self._onset = self._current, intent, now
        return self.grip.frame(self._current, now - self._onset, self._rng, previous=self._previous,
                               hold=self.hold)
