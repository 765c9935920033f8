"""The participant's questionnaire window (pygame): large text, 1 to 10, mouse, touch or keys.

The rules live in :class:`study.ui.ratings.QuestionnaireState`; this module
only turns pygame events into its inputs and draws it. Paper forms come in
through :func:`import_ratings_csv`.

Example
-------
>>> ratings = run_questionnaire(protocol["questionnaire"]["items"],
...                             protocol["questionnaire"]["scale"],
...                             subtitle="Condition: joystick")   # doctest: +SKIP
>>> ratings["mental"]                                             # doctest: +SKIP
4
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

from study.ui import draw
from study.ui.ratings import (
    QuestionnaireItem,
    QuestionnaireState,
    RatingError,
    hit,
    import_ratings_csv,
    layout,
)
from study.ui.window import AnswerScreen

__all__ = [
    "QuestionnaireAborted",
    "QuestionnaireWindow",
    "RatingError",
    "import_ratings_csv",
    "run_questionnaire",
]

log = logging.getLogger(__name__)


class QuestionnaireAborted(RuntimeError):
    """The window was closed (or Escape pressed) before the ratings were submitted."""


class QuestionnaireWindow(AnswerScreen):
    """The questionnaire in a pygame window.

    Parameters
    ----------
    items : sequence of mapping or QuestionnaireItem
        The protocol's ``[questionnaire].items`` (key, label, text, inverted).
    scale : (int, int)
        The protocol's ``[questionnaire].scale``, inclusive.
    step : int
        Spacing of the ratings (``[questionnaire].step``; 5 for the standard TLX).
    control : {"buttons", "slider"}
        Number buttons, or a scale line with a tick per rating that the
        participant taps or drags along (``[questionnaire].control``).
    one_at_a_time : bool
        One item per page (default) or all items on one page.
    instructions : str
        One line shown under the title (the protocol's ``[questionnaire].instructions``).
    anchors : (str, str)
        Words under the lowest and the highest value (``[questionnaire].anchors``);
        an item's own ``anchors`` replace them on its scale.
    title, subtitle : str
        Shown at the top (e.g. "Questionnaire", "Condition 2 of 3").
    size : (int, int)
        Window size in pixels when not fullscreen.
    fullscreen : bool
        Fill the participant's screen.

    Notes
    -----
    Use :meth:`run` to block until the participant submits, or call
    :meth:`step` in your own loop. Escape or closing the window aborts.
    """

    def __init__(
        self,
        items: Sequence[Mapping[str, Any] | QuestionnaireItem],
        scale: Sequence[int] = (1, 10),
        *,
        step: int = 1,
        control: str = "buttons",
        one_at_a_time: bool = True,
        instructions: str = "",
        anchors: Sequence[str] = ("Very low", "Very high"),
        title: str = "Questionnaire",
        subtitle: str = "",
        size: tuple[int, int] = (1024, 768),
        fullscreen: bool = False,
    ) -> None:
        self.state = QuestionnaireState(items, scale, step=step, one_at_a_time=one_at_a_time, control=control)
        self.instructions = instructions
        self.anchors = (str(anchors[0]), str(anchors[1]))
        self.title = title
        self.subtitle = subtitle
        self.size = size
        self.fullscreen = fullscreen
        self.aborted = False
        self._surface: Any = None
        self._created = False

    @classmethod
    def from_spec(cls, spec: Any, **options: Any) -> QuestionnaireWindow:
        """The window for a ``study.protocol.QuestionnaireSpec`` (items, scale, wording)."""
        options.setdefault("instructions", spec.instructions)
        options.setdefault("anchors", spec.anchors)
        options.setdefault("step", spec.step)
        options.setdefault("control", spec.control)
        return cls(spec.items, spec.scale, **options)

    def press(self, name: str) -> None:
        self.state.press(name)

    def pointer(self, event: Any, size: tuple[int, int]) -> None:
        point = draw.pointer_position(event, size)
        dragged = draw.drag_position(event, size) if self.state.control == "slider" else None
        if point is not None:
            action = hit(layout(self.state, size)["targets"], *point)
            if action is not None:
                self.state.click(action)
        elif dragged is not None:  # sliding along the scale line re-rates; nothing else reacts to a drag
            action = hit(layout(self.state, size)["targets"], *dragged)
            if action is not None and action.kind == "rate":
                self.state.click(action)

    def answer(self) -> dict[str, int] | None:
        return self.state.result

    def aborted_error(self) -> Exception:
        answered = [k for k, v in self.state.ratings.items() if v is not None]
        return QuestionnaireAborted(
            f"questionnaire closed before it was submitted (answered: {answered!r}); "
            "use import_ratings_csv for a paper form"
        )

    def run(self, *, fps: float = 30.0, timeout_s: float | None = None) -> dict[str, int]:
        """Show the questionnaire until the participant submits it.

        Parameters
        ----------
        fps : float
            Redraw rate, Hz.
        timeout_s : float, optional
            Give up after this long (wall clock), s.

        Returns
        -------
        dict
            Item key -> rating, in the protocol's order.

        Raises
        ------
        QuestionnaireAborted
            On Escape, a closed window or the timeout; nothing is returned.
        """
        result: dict[str, int] = self._run(fps, timeout_s)
        log.info("questionnaire submitted: %s", result)
        return result

    def draw(self) -> None:
        """Draw the current page and show it."""
        import pygame

        surface = self._surface
        surface.fill(draw.BACKGROUND)
        width, height = surface.get_size()
        page = layout(self.state, (width, height))
        base = page["font"]
        head = f"{self.title}  {self.subtitle}".strip()
        y = draw.draw_text(surface, head, (width // 20, height // 40), max(16, height // 30), draw.MUTED)
        if self.instructions and not self.state.done:
            draw.draw_text(surface, self.instructions, (width // 20, y), max(16, height // 30), draw.TEXT)
        if self.state.done:
            draw.draw_text(surface, "Thank you!", (width // 2, height // 2), height // 8, anchor="center")
        elif self.state.one_at_a_time:
            self._draw_single(surface, page, base)
        else:
            self._draw_all(surface, page, base)
        rect = page["message"]
        if self.state.message:
            draw.draw_text(surface, self.state.message, (rect.x, rect.y), base, draw.BAD, width=rect.w)
        pygame.display.flip()

    def _anchors(self, index: int) -> tuple[str, str]:
        own = self.state.items[index].anchors
        return own if own is not None else self.anchors

    def _draw_values(self, surface: Any, page: dict[str, Any], index: int, first: int, size: int) -> None:
        if self.state.control == "slider":
            self._draw_slider(surface, page["targets"][first : first + len(self.state.values)], index, size)
            return
        chosen = self.state.value_of(index)
        current = index == self.state.current
        for target in page["targets"][first : first + len(self.state.values)]:
            value = target.action.value
            fill = draw.SELECTED if value == chosen else draw.BUTTON
            border = draw.ACCENT if current and value == chosen else None
            draw.draw_button(surface, target.rect, str(value), size=size, fill=fill, border=border)

    def _draw_slider(self, surface: Any, strips: Sequence[Any], index: int, size: int) -> None:
        """The scale line: a tick per rating (taller every tenth and at the middle), the knob once rated."""
        import pygame

        values = list(self.state.values)
        centres = [(t.rect.x + t.rect.w / 2) for t in strips]
        band = strips[0].rect
        y = band.y + band.h // 2
        line = max(3, band.h // 22)
        pygame.draw.line(surface, draw.MUTED, (centres[0], y), (centres[-1], y), line)
        n = len(values)
        major = max(1, (n - 1) // 10)  # 21 ticks (0..100 in fives): a label every 10
        for k, (value, x) in enumerate(zip(values, centres, strict=True)):
            middle = 2 * k == n - 1
            tall = band.h * (0.34 if middle else 0.24 if k % major == 0 else 0.13)
            pygame.draw.line(surface, draw.TEXT, (x, y - tall), (x, y + tall), max(2, line // 2 + (2 if middle else 0)))
            if k % major == 0 or k == n - 1:
                draw.draw_text(surface, str(value), (int(x), int(y + band.h * 0.38)), int(size * 0.7), draw.MUTED,
                               anchor="midtop")
        chosen = self.state.value_of(index)
        above = int(y - band.h * 0.4)  # the hint and the chosen value sit clear of the middle tick (0.34)
        if chosen is None:
            draw.draw_text(surface, "Tap the line, or drag along it", (int((centres[0] + centres[-1]) / 2), above),
                           int(size * 0.6), draw.MUTED, anchor="midbottom")
        else:
            x = centres[values.index(chosen)]
            radius = max(8, band.h // 6)
            pygame.draw.circle(surface, draw.SELECTED, (int(x), y), radius)
            if index == self.state.current:
                pygame.draw.circle(surface, draw.ACCENT, (int(x), y), radius, width=3)
            draw.draw_text(surface, str(chosen), (int(x), above), int(size * 0.9), draw.ACCENT, anchor="midbottom")

    def _draw_single(self, surface: Any, page: dict[str, Any], base: int) -> None:
        width, height = surface.get_size()
        index, text_rect, first = page["rows"][0]
        item = self.state.items[index]
        n = len(self.state.items)
        draw.draw_text(surface, f"Question {index + 1} of {n}", (width - width // 20, height // 40),
                       max(16, height // 30), draw.MUTED, anchor="topright")
        y = draw.draw_text(surface, item.label, (text_rect.x, text_rect.y), int(base * 2.0), draw.ACCENT,
                           width=text_rect.w)
        y = draw.draw_text(surface, item.text, (text_rect.x, y + base // 2), int(base * 1.3), width=text_rect.w)
        if item.definition:
            draw.draw_text(surface, item.definition, (text_rect.x, y + base // 3), int(base * 0.8), draw.MUTED,
                           width=text_rect.w)
        self._draw_values(surface, page, index, first, int(base * 1.4))
        buttons = page["targets"][first : first + len(self.state.values)]
        below = buttons[0].rect.y + buttons[0].rect.h + base // 3 + (base // 2 if self.state.control == "slider" else 0)
        low_word, high_word = self._anchors(index)
        draw.draw_text(surface, low_word, (buttons[0].rect.x, below), base, draw.MUTED)
        right = buttons[-1].rect.x + buttons[-1].rect.w
        draw.draw_text(surface, high_word, (right, below), base, draw.MUTED, anchor="topright")
        for target in page["targets"][first + len(self.state.values) :]:
            label = {"back": "< Back", "next": "Next >", "submit": "Done"}[target.action.kind]
            fill = draw.GOOD if target.action.kind == "submit" else draw.BUTTON
            draw.draw_button(surface, target.rect, label, size=int(base * 1.2), fill=fill)

    def _draw_all(self, surface: Any, page: dict[str, Any], base: int) -> None:
        import pygame

        for index, text_rect, first in page["rows"]:
            item = self.state.items[index]
            if index == self.state.current:
                pygame.draw.rect(surface, draw.ACCENT, (text_rect.x - 14, text_rect.y, 6, text_rect.h * 2))
            label = draw.font(int(base * 1.2)).render(item.label, True, draw.ACCENT)
            surface.blit(label, (text_rect.x, text_rect.y))
            x = text_rect.x + label.get_width() + base
            draw.draw_text(
                surface, item.text, (x, text_rect.y + base // 5), base, width=text_rect.w - (x - text_rect.x)
            )
            self._draw_values(surface, page, index, first, base)
            if item.anchors is not None:  # this item's own words at the ends of its scale
                strips = page["targets"][first : first + len(self.state.values)]
                below = strips[0].rect.y + strips[0].rect.h + int(base * 0.5)
                draw.draw_text(surface, item.anchors[0], (strips[0].rect.x, below), int(base * 0.8), draw.MUTED)
                draw.draw_text(surface, item.anchors[1], (strips[-1].rect.x + strips[-1].rect.w, below),
                               int(base * 0.8), draw.MUTED, anchor="topright")
        width = surface.get_width()
        scale_note = f"{self.state.low} = {self.anchors[0]}    {self.state.high} = {self.anchors[1]}"
        draw.draw_text(surface, scale_note, (width - width // 20, surface.get_height() // 40),
                       max(16, surface.get_height() // 30), draw.MUTED, anchor="topright")
        submit = page["targets"][-1]
        draw.draw_button(surface, submit.rect, "Done", size=int(base * 1.4), fill=draw.GOOD)



def run_questionnaire(
    items: Sequence[Mapping[str, Any] | QuestionnaireItem],
    scale: Sequence[int] = (1, 10),
    **options: Any,
) -> dict[str, int]:
    """Show the questionnaire and return item key -> rating once submitted.

    ``options`` go to :class:`QuestionnaireWindow` (``one_at_a_time``,
    ``title``, ``subtitle``, ``size``, ``fullscreen``), except ``timeout_s``
    and ``fps``, which go to :meth:`QuestionnaireWindow.run`.

    Raises
    ------
    QuestionnaireAborted
        When the window is closed or Escape is pressed before submitting.
    """
    run_options = {k: options.pop(k) for k in ("timeout_s", "fps") if k in options}
    with QuestionnaireWindow(items, scale, **options) as window:
        return window.run(**run_options)
