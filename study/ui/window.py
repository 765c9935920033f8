"""The part every Tac-Nav screen shares: taking over pygame's one window.

pygame has a single window; the questionnaire, the experimenter console and
the calibration prompts take it over in turn (:func:`study.ui.draw.open_window`).
A screen subclasses :class:`Window`, sets ``size``, ``fullscreen`` and
``title``, and draws on ``self._surface``. A participant screen that runs
until it has an answer (the questionnaire, the TLX comparisons) subclasses
:class:`AnswerScreen`, which owns the event loop.
"""

from __future__ import annotations

import time
from pathlib import Path
from types import TracebackType
from typing import Any

from interfaces.compat import Self
from interfaces.sdl_events import get_events
from study.ui import draw

__all__ = ["AnswerScreen", "Window", "key_name"]


class Window:
    """Open, screenshot and close one screen; a context manager.

    Attributes
    ----------
    size : (int, int)
        Window size, pixels (ignored in fullscreen).
    fullscreen : bool
        Fill the display.
    title : str
        Window caption.
    """

    size: tuple[int, int]
    fullscreen: bool
    title: str
    _surface: Any = None
    _created: bool = False

    def open(self) -> Self:
        """Open (or take over) the window."""
        self._surface, self._created = draw.open_window(self.size, fullscreen=self.fullscreen, title=self.title)
        return self

    def _ensure(self) -> Any:
        """The display surface, opening the window if needed (cheap when it is ours)."""
        return self.open()._surface

    def save_screenshot(self, path: str | Path) -> Path:
        """Write the last drawn frame to ``path`` (PNG)."""
        if self._surface is None:
            self.open()
        return draw.save_surface(self._surface, path)

    def close(self) -> None:
        """Close the window if this screen opened it."""
        import pygame

        if self._created:
            pygame.display.quit()
        self._surface = None

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def key_name(event: Any) -> str | None:
    """The name a screen's ``press`` takes for a KEYDOWN event (a digit, "left", "enter", ...), or None."""
    import pygame

    if pygame.K_0 <= event.key <= pygame.K_9:
        return chr(event.key)
    names = {getattr(pygame, f"K_KP_{d}"): str(d) for d in range(10)}
    names |= {
        pygame.K_LEFT: "left",
        pygame.K_RIGHT: "right",
        pygame.K_UP: "up",
        pygame.K_DOWN: "down",
        pygame.K_TAB: "tab",
        pygame.K_RETURN: "enter",
        pygame.K_KP_ENTER: "enter",
        pygame.K_BACKSPACE: "back",
    }
    if event.key in names:
        return names[event.key]
    text = getattr(event, "unicode", "")
    return text if len(text) == 1 and text.isdigit() else None


class AnswerScreen(Window):
    """A participant screen shown until it has an answer: keys and taps in, redraw, repeat.

    Subclasses implement :meth:`press` (a key by :func:`key_name`),
    :meth:`pointer` (any other event), :meth:`answer` (None until done),
    :meth:`draw` and :meth:`aborted_error`. Escape or closing the window sets
    ``aborted``.
    """

    aborted: bool = False

    def press(self, name: str) -> None:
        raise NotImplementedError

    def pointer(self, event: Any, size: tuple[int, int]) -> None:
        raise NotImplementedError

    def answer(self) -> Any:
        raise NotImplementedError

    def draw(self) -> None:
        raise NotImplementedError

    def aborted_error(self) -> Exception:
        raise NotImplementedError

    def open(self) -> Self:
        """Open (or take over) the window and draw the first page."""
        super().open()
        self.draw()
        return self

    def step(self) -> Any:
        """Handle the pending pygame events, redraw, and return the answer once there is one."""
        import pygame

        if self._surface is None:
            self.open()
        for event in get_events():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                self.aborted = True
                break
            if event.type == pygame.KEYDOWN:
                name = key_name(event)
                if name is not None:
                    self.press(name)
                continue
            self.pointer(event, self._surface.get_size())
        self.draw()
        return self.answer()

    def _run(self, fps: float, timeout_s: float | None) -> Any:
        """Step at ``fps`` until there is an answer; :meth:`aborted_error` on abort or timeout (wall clock, s)."""
        import pygame

        self.open()
        clock = pygame.time.Clock()
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            answer = self.step()
            if answer is not None:
                return answer
            if self.aborted or (deadline is not None and time.monotonic() > deadline):
                raise self.aborted_error()
            clock.tick(fps)
