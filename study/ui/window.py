"""The part every Tac-Nav screen shares: taking over pygame's one window.

pygame has a single window; the questionnaire, the experimenter console and
the calibration prompts take it over in turn (:func:`study.ui.draw.open_window`).
A screen subclasses :class:`Window`, sets ``size``, ``fullscreen`` and
``title``, and draws on ``self._surface``.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import Any

from interfaces.compat import Self
from study.ui import draw

__all__ = ["Window"]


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
