"""The calibration screens: what to do for each intent, and the accept / redo prompt.

The calibration flow calls :meth:`CalibrationScreen.show_prompt` on every tick
with plain values (intent, stage, seconds left, sample number); the screen
draws big text for the participant and returns the keys the experimenter
pressed. After training, :meth:`CalibrationScreen.ask_accept` shows the
cross-validated accuracy and the per-class confusion and returns a
:class:`CalibrationDecision`: accept, redo one intent's samples, or abort.
The decision rules are :class:`AcceptPromptState`, testable without pygame.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from interfaces.sdl_events import get_events
from interfaces.types import INTENT_LABELS
from study.ui import draw
from study.ui.window import Window

__all__ = [
    "DEFAULT_INSTRUCTIONS",
    "AcceptPromptState",
    "CalibrationDecision",
    "CalibrationScreen",
]

#: intent -> (headline, what to do), shown to the participant.
DEFAULT_INSTRUCTIONS: dict[str, tuple[str, str]] = {
    "turn_left": ("TURN LEFT", "Hold the handle the way you naturally would to ask the robot to turn left."),
    "turn_right": ("TURN RIGHT", "Hold the handle the way you naturally would to ask the robot to turn right."),
    "speed_up": ("SPEED UP", "Hold the handle the way you naturally would to ask the robot to go faster."),
    "stop": ("STOP", "Hold the handle the way you naturally would to ask the robot to stop."),
    "neutral": ("JUST HOLD", "Hold the handle as you would while walking along, without asking for anything."),
}

STAGES = ("ready", "recording", "rest")


class CalibrationDecision(NamedTuple):
    """The experimenter's decision on a trained calibration.

    Attributes
    ----------
    action : str
        "accept", "redo" (record ``intent``'s samples again) or "abort".
    intent : str or None
        The intent to redo (an ``Intent`` value), for "redo" only.
    """

    action: str
    intent: str | None = None


class AcceptPromptState:
    """Rules of the accept / redo prompt; keys and clicks arrive as plain values.

    Parameters
    ----------
    labels : sequence of str
        The intents, in the confusion matrix's row order.

    Notes
    -----
    Keys: "a" or "enter" accepts; a digit 1..n selects that row's intent;
    "up" / "down" move the selection; "r" redoes the selected intent;
    "escape" aborts. Redo without a selection only shows a message.
    """

    def __init__(self, labels: Sequence[str]) -> None:
        self.labels = [str(label) for label in labels]
        self.selected: int | None = None
        self.decision: CalibrationDecision | None = None
        self.message = ""

    def select(self, index: int) -> None:
        """Select row ``index`` (clamped) as the intent to redo."""
        self.selected = min(max(index, 0), len(self.labels) - 1)
        self.message = ""

    def redo(self) -> None:
        """Decide to redo the selected intent (or ask for a selection)."""
        if self.selected is None:
            self.message = f"Choose an intent to redo first (keys 1-{len(self.labels)} or click its row)"
            return
        self.decision = CalibrationDecision("redo", self.labels[self.selected])

    def press(self, key: str) -> None:
        """Handle one key by pygame name ("a", "return", "1", "up", "r", "escape")."""
        if self.decision is not None:
            return
        if key in ("a", "return", "enter"):
            self.decision = CalibrationDecision("accept")
        elif key == "escape":
            self.decision = CalibrationDecision("abort")
        elif key == "r":
            self.redo()
        elif key.isdigit() and 1 <= int(key) <= len(self.labels):
            self.select(int(key) - 1)
        elif key in ("up", "down"):
            step = 1 if key == "down" else -1
            self.select(0 if self.selected is None else self.selected + step)

    def click(self, target: str, index: int = -1) -> None:
        """Apply a click: ``target`` in {"row", "accept", "redo"}."""
        if self.decision is not None:
            return
        if target == "row":
            self.select(index)
        elif target == "accept":
            self.decision = CalibrationDecision("accept")
        elif target == "redo":
            self.redo()


def check_confusion(confusion: ArrayLike, labels: Sequence[str]) -> NDArray[np.int64]:
    """The confusion matrix as an (n, n) int array; rows true, columns predicted.

    Raises
    ------
    ValueError
        When it is not square with one row per label, or has negative or non-integer counts.
    """
    matrix = np.asarray(confusion)
    n = len(labels)
    if matrix.shape != (n, n) or not np.all(np.isfinite(matrix)) or np.any(matrix < 0) or np.any(matrix % 1):
        raise ValueError(
            f"confusion matrix {matrix.tolist()!r}: expected {n} x {n} non-negative counts (rows true, cols predicted)"
        )
    return matrix.astype(np.int64)


def prompt_layout(n: int, size: tuple[int, int]) -> dict[str, Any]:
    """Rectangles of the accept prompt: ``"cells"`` (n, n+2) grid rows, ``"accept"``, ``"redo"``, ``"unit"``."""
    width, height = size
    unit = max(12, height // 32)
    top = int(height * 0.25)
    row_h = min(int(unit * 2.2), int(height * 0.5) // (n + 1))
    first_w = width // 4
    cell_w = (width - 2 * unit - first_w) // (n + 1)
    rows = [
        [draw.Rect(unit, top + (r + 1) * row_h, first_w, row_h)]
        + [draw.Rect(unit + first_w + c * cell_w, top + (r + 1) * row_h, cell_w, row_h) for c in range(n + 1)]
        for r in range(n)
    ]
    header = [draw.Rect(unit + first_w + c * cell_w, top, cell_w, row_h) for c in range(n + 1)]
    button_w, button_h = width // 3, int(unit * 2.6)
    y = height - unit - button_h
    return {
        "rows": rows,
        "header": header,
        "accept": draw.Rect(width - unit - button_w, y, button_w, button_h),
        "redo": draw.Rect(unit, y, button_w, button_h),
        "unit": unit,
    }


def _prompt_actions() -> list[str]:
    """The prompt's keys since the last frame: "abort" (window closed or ESC) and "pause" (SPACE), in order."""
    import pygame

    actions: list[str] = []
    for event in get_events():
        if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
            actions.append("abort")
        elif event.type == pygame.KEYDOWN and event.key == pygame.K_SPACE:
            actions.append("pause")
    return actions


def _draw_stage(surface: Any, stage: str, seconds_left: float, unit: int) -> None:
    """The middle of the prompt: the countdown ("ready"), the recording mark and time left, or "Relax"."""
    import pygame

    width, height = surface.get_size()
    centre = (width // 2, int(height * 0.64))
    if stage == "ready":
        draw.draw_text(surface, "Get ready", (centre[0], centre[1] - height // 7), int(unit * 1.6), draw.MUTED,
                       anchor="center")
        draw.draw_text(surface, f"{max(0, int(np.ceil(seconds_left)))}", centre, height // 4, anchor="center")
    elif stage == "recording":
        radius = unit
        label = draw.font(height // 9).render("RECORDING", True, draw.BAD)
        x = centre[0] - (label.get_width() + 3 * radius) // 2
        pygame.draw.circle(surface, draw.BAD, (x + radius, centre[1]), radius)
        surface.blit(label, label.get_rect(midleft=(x + 3 * radius, centre[1])))
        draw.draw_text(surface, f"hold it... {max(0.0, seconds_left):.1f} s", (centre[0], centre[1] + height // 9),
                       int(unit * 1.4), anchor="center")
    else:
        draw.draw_text(surface, "Relax", centre, height // 8, draw.GOOD, anchor="center")
        draw.draw_text(surface, f"next in {max(0.0, seconds_left):.0f} s", (centre[0], centre[1] + height // 10),
                       int(unit * 1.2), draw.MUTED, anchor="center")


class CalibrationScreen(Window):
    """Big-text calibration prompts for the participant, and the experimenter's accept prompt.

    Parameters
    ----------
    size : (int, int)
        Window size, pixels, when not fullscreen.
    fullscreen : bool
        Fill the screen.
    instructions : mapping, optional
        Intent value -> (headline, what to do); defaults to :data:`DEFAULT_INSTRUCTIONS`.
    title : str
        Window caption.

    Notes
    -----
    :meth:`show_prompt` returns "abort" for Escape or a closed window and
    "pause" for SPACE; the calibration flow decides what to do with them.
    """

    def __init__(
        self,
        *,
        size: tuple[int, int] = (1024, 768),
        fullscreen: bool = False,
        instructions: Mapping[str, tuple[str, str]] | None = None,
        title: str = "Tac-Nav calibration",
    ) -> None:
        self.size = size
        self.fullscreen = fullscreen
        self.instructions = dict(DEFAULT_INSTRUCTIONS if instructions is None else instructions)
        self._accuracy_label = "Cross-validated accuracy"  # set by ask_accept
        self.title = title
        self._surface: Any = None
        self._created = False

    def show_prompt(
        self,
        intent: str,
        *,
        stage: str,
        seconds_left: float,
        sample: int,
        total: int,
        intent_index: int | None = None,
        n_intents: int | None = None,
    ) -> list[str]:
        """Draw one frame of the participant's prompt and return the actions since the last call.

        Parameters
        ----------
        intent : str
            The intent being recorded (an ``Intent`` value such as "turn_left").
        stage : str
            "ready" (countdown before recording), "recording" or "rest".
        seconds_left : float
            Time left in this stage, s.
        sample, total : int
            The sample being recorded (1-based) and the samples for this intent.
        intent_index, n_intents : int, optional
            Which intent this is (1-based) of how many, for the header.

        Returns
        -------
        list of str
            "abort" and / or "pause", in the order pressed.
        """
        import pygame

        intent = str(getattr(intent, "value", intent))
        if stage not in STAGES:
            raise ValueError(f"calibration stage {stage!r}: expected one of {STAGES}")
        surface = self._ensure()
        actions = _prompt_actions()
        width, height = surface.get_size()
        surface.fill(draw.BACKGROUND)
        unit = max(12, height // 32)
        which = f"intent {intent_index} of {n_intents}" if intent_index and n_intents else ""
        draw.draw_text(surface, f"Calibration  {which}".strip(), (unit, unit), unit, draw.MUTED)
        draw.draw_text(surface, f"sample {sample}/{total}", (width - unit, unit), int(unit * 1.4), anchor="topright")
        headline, hint = self.instructions.get(intent, (intent.replace("_", " ").upper(), ""))
        colour = draw.INTENT_COLOURS.get(intent, draw.ACCENT)
        y = draw.draw_text(surface, headline, (width // 2, int(height * 0.12)), height // 6, colour, anchor="midtop")
        draw.draw_text(surface, hint, (width // 2, y + unit), int(unit * 1.5), anchor="midtop", width=width - 4 * unit)
        _draw_stage(surface, stage, seconds_left, unit)
        bar = draw.Rect(2 * unit, height - 2 * unit, width - 4 * unit, unit // 2 + 4)
        pygame.draw.rect(surface, draw.BUTTON, pygame.Rect(bar))
        done = max(0, min(sample - (stage != "rest"), total)) / max(total, 1)
        pygame.draw.rect(surface, colour, (bar.x, bar.y, round(bar.w * done), bar.h))
        pygame.display.flip()
        return actions

    def draw_accept(self, state: AcceptPromptState, cv_accuracy: float, confusion: NDArray[np.int64]) -> dict[str, Any]:
        """Draw the accept / redo prompt; returns its layout (for hit testing)."""
        import pygame

        surface = self._ensure()
        width, height = surface.get_size()
        surface.fill(draw.BACKGROUND)
        n = len(state.labels)
        page = prompt_layout(n, (width, height))
        unit = page["unit"]
        draw.draw_text(surface, "Calibration result", (unit, unit), int(unit * 1.4), draw.MUTED)
        draw.draw_text(surface, f"{self._accuracy_label}: {100 * cv_accuracy:.1f} %", (unit, int(unit * 3)),
                       int(unit * 2.2), draw.ACCENT)
        draw.draw_text(surface, "rows: intent asked for; columns: predicted (counts); last column: recall",
                       (unit, page["header"][0].y - unit), int(unit * 0.8), draw.MUTED)
        short = [label.replace("_", " ") for label in state.labels]
        for cell, text in zip(page["header"], [*short, "recall"], strict=True):
            draw.draw_text(surface, text, (cell.x + cell.w // 2, cell.y + cell.h // 2), int(unit * 0.8), draw.MUTED,
                           anchor="center")
        totals = confusion.sum(axis=1)
        for r, row in enumerate(page["rows"]):
            if state.selected == r:
                first = row[0]
                pygame.draw.rect(surface, draw.SELECTED, (first.x, first.y, row[-1].x + row[-1].w - first.x, first.h),
                                 border_radius=4)
            label = f"{r + 1}  {short[r]}"
            draw.draw_text(surface, label, (row[0].x + unit // 2, row[0].y + row[0].h // 2), unit, anchor="midleft")
            for c in range(n):
                cell = row[1 + c]
                frac = confusion[r, c] / totals[r] if totals[r] else 0.0
                shade = tuple(round(a + (b - a) * frac) for a, b in zip(draw.PANEL, (0, 114, 178), strict=True))
                pygame.draw.rect(surface, shade, pygame.Rect(cell).inflate(-4, -4), border_radius=3)
                draw.draw_text(surface, str(int(confusion[r, c])), (cell.x + cell.w // 2, cell.y + cell.h // 2), unit,
                               anchor="center")
            recall = confusion[r, r] / totals[r] if totals[r] else float("nan")
            cell = row[-1]
            draw.draw_text(surface, f"{100 * recall:.0f} %", (cell.x + cell.w // 2, cell.y + cell.h // 2), unit,
                           draw.ACCENT, anchor="center")
        redo = f"Redo {short[state.selected]} (R)" if state.selected is not None else "Redo... (1-5, then R)"
        draw.draw_button(surface, page["redo"], redo, size=int(unit * 1.1))
        draw.draw_button(surface, page["accept"], "Accept (A / Enter)", size=int(unit * 1.1), fill=draw.GOOD)
        last_row = page["rows"][-1][0]
        if state.message:
            draw.draw_text(surface, state.message, (unit, last_row.y + last_row.h + unit), unit, draw.BAD)
        draw.draw_text(surface, "ESC aborts the calibration", (width // 2, page["redo"].y + page["redo"].h // 2),
                       int(unit * 0.8), draw.MUTED, anchor="center")
        pygame.display.flip()
        return page

    def step_accept(self, state: AcceptPromptState, cv_accuracy: float, confusion: NDArray[np.int64]) -> None:
        """Feed the pending pygame events to ``state`` and redraw the prompt."""
        import pygame

        page = prompt_layout(len(state.labels), self._ensure().get_size())
        for event in get_events():
            if event.type == pygame.QUIT:
                state.press("escape")
            elif event.type == pygame.KEYDOWN:
                state.press(pygame.key.name(event.key))
            else:
                point = draw.pointer_position(event, self._surface.get_size())
                if point is None:
                    continue
                if page["accept"].contains(*point):
                    state.click("accept")
                elif page["redo"].contains(*point):
                    state.click("redo")
                for index, row in enumerate(page["rows"]):
                    if row[0].y <= point[1] < row[0].y + row[0].h and row[0].x <= point[0] < row[-1].x + row[-1].w:
                        state.click("row", index)
        self.draw_accept(state, cv_accuracy, confusion)

    def ask_accept(
        self,
        cv_accuracy: float,
        confusion: ArrayLike,
        *,
        labels: Sequence[str] | None = None,
        what: str = "Cross-validated accuracy",
        fps: float = 30.0,
        timeout_s: float | None = None,
    ) -> CalibrationDecision:
        """Show the calibration result and wait for accept, redo one intent, or abort.

        Parameters
        ----------
        cv_accuracy : float
            Cross-validated accuracy, 0..1.
        confusion : array-like of shape (n, n)
            Counts, rows the intent asked for, columns the prediction.
        labels : sequence of str, optional
            Row / column intents; default the five intents in label order 0..4.
        what : str
            How the accuracy was measured, shown before it ("Accuracy on the
            held-out 20 %" for the paper's split).
        fps : float
            Redraw rate, Hz.
        timeout_s : float, optional
            Give up after this long (wall clock), s, returning "abort".

        Raises
        ------
        ValueError
            For an accuracy outside 0..1 or a malformed confusion matrix.
        """
        import pygame

        names = [i.value for i in INTENT_LABELS] if labels is None else [str(v) for v in labels]
        if not 0.0 <= float(cv_accuracy) <= 1.0:
            raise ValueError(f"cross-validated accuracy {cv_accuracy!r}: expected a fraction in 0..1")
        matrix = check_confusion(confusion, names)
        self._accuracy_label = what
        state = AcceptPromptState(names)
        clock = pygame.time.Clock()
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while state.decision is None:
            self.step_accept(state, float(cv_accuracy), matrix)
            if deadline is not None and time.monotonic() > deadline:
                return CalibrationDecision("abort")
            if state.decision is None:
                clock.tick(fps)
        return state.decision

