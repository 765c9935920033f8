"""Drawing helpers shared by the study's pygame screens.

Fonts, colours, word wrapping, the window, buttons and screenshots. pygame is
imported inside the functions, so importing this module needs no display.
All sizes are pixels; colours are ``(r, g, b)`` tuples.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

if TYPE_CHECKING:  # pragma: no cover
    import pygame

__all__ = [
    "BACKGROUND",
    "INTENT_COLOURS",
    "MUTED",
    "TEXT",
    "Rect",
    "draw_button",
    "drag_position",
    "draw_text",
    "font",
    "layout_row",
    "open_window",
    "pointer_position",
    "save_surface",
    "wrap_text",
]

Colour = tuple[int, int, int]

BACKGROUND: Colour = (18, 20, 26)
PANEL: Colour = (32, 36, 46)
TEXT: Colour = (235, 235, 235)
MUTED: Colour = (150, 155, 165)
ACCENT: Colour = (255, 196, 0)
GOOD: Colour = (60, 180, 90)
BAD: Colour = (220, 50, 47)
BUTTON: Colour = (58, 64, 80)
SELECTED: Colour = (30, 120, 220)

#: One colour per intent value (colour-blind-safe Okabe-Ito palette).
INTENT_COLOURS: dict[str, Colour] = {
    "turn_left": (0, 114, 178),
    "turn_right": (230, 159, 0),
    "speed_up": (0, 158, 115),
    "stop": (213, 94, 0),
    "neutral": (120, 120, 120),
}


class Rect(NamedTuple):
    """An axis-aligned screen rectangle, pixels (origin top left)."""

    x: int
    y: int
    w: int
    h: int

    def contains(self, px: float, py: float) -> bool:
        """True when the point ``(px, py)`` lies inside the rectangle."""
        return self.x <= px < self.x + self.w and self.y <= py < self.y + self.h


_FONTS: dict[int, Any] = {}


def font(size: int) -> pygame.font.Font:
    """pygame's bundled sans-serif font at ``size`` pixels (cached until ``pygame.quit()``)."""
    import pygame

    if not pygame.font.get_init():
        pygame.font.init()
    if not _FONTS:
        pygame.register_quit(_FONTS.clear)  # fonts die with pygame.quit(): forget them then
    size = int(size)
    if size not in _FONTS:
        _FONTS[size] = pygame.font.Font(None, size)
    loaded: pygame.font.Font = _FONTS[size]
    return loaded


def wrap_text(text: str, width: int, size: int) -> list[str]:
    """Split ``text`` into lines no wider than ``width`` pixels at font ``size``.

    A single word wider than ``width`` gets a line of its own.
    """
    face = font(size)
    lines: list[str] = []
    for paragraph in text.split("\n"):
        line = ""
        for word in paragraph.split():
            candidate = f"{line} {word}".strip()
            if line and face.size(candidate)[0] > width:
                lines.append(line)
                line = word
            else:
                line = candidate
        lines.append(line)
    return lines


def draw_text(
    surface: pygame.Surface,
    text: str,
    pos: tuple[int, int],
    size: int,
    colour: Colour = TEXT,
    *,
    anchor: str = "topleft",
    width: int | None = None,
) -> int:
    """Draw ``text`` and return the y just below it.

    Parameters
    ----------
    surface : pygame.Surface
        Where to draw.
    text : str
        The text; wrapped to ``width`` pixels when ``width`` is given.
    pos : (int, int)
        The anchor point, pixels.
    size : int
        Font size, pixels.
    colour : (int, int, int)
        Text colour.
    anchor : str
        A pygame ``Rect`` attribute the anchor point sets: ``"topleft"``,
        ``"midtop"``, ``"center"``, ``"topright"``...
    width : int, optional
        Wrap width, pixels; lines after the first continue below.
    """
    face = font(size)
    lines = wrap_text(text, width, size) if width else [text]
    x, y = pos
    for line in lines:
        image = face.render(line, True, colour)
        rect = image.get_rect(**{anchor: (x, y)})
        surface.blit(image, rect)
        y = rect.bottom + size // 6
    return y


def draw_button(
    surface: pygame.Surface,
    rect: Rect,
    label: str,
    *,
    size: int,
    fill: Colour = BUTTON,
    colour: Colour = TEXT,
    border: Colour | None = None,
) -> None:
    """Draw a rounded button with a centred label."""
    import pygame

    box = pygame.Rect(rect)
    pygame.draw.rect(surface, fill, box, border_radius=max(4, rect.h // 6))
    if border is not None:
        pygame.draw.rect(surface, border, box, width=3, border_radius=max(4, rect.h // 6))
    draw_text(surface, label, box.center, size, colour, anchor="center")


def open_window(
    size: tuple[int, int], *, fullscreen: bool = False, title: str = "Tac-Nav"
) -> tuple[pygame.Surface, bool]:
    """Return the display surface, creating or resizing the window as needed.

    pygame has one window: screens take it over in turn. The window is reused
    when it already has the wanted size and mode.

    Parameters
    ----------
    size : (int, int)
        Window size, pixels; ignored in fullscreen (the desktop size is used).
    fullscreen : bool
        Open a fullscreen window (for the participant's screen).
    title : str
        Window caption.

    Returns
    -------
    surface : pygame.Surface
        The display surface.
    created : bool
        True when this call initialised the display (the caller may quit it).
    """
    import pygame

    created = not pygame.display.get_init()
    if created:
        pygame.display.init()
    if not pygame.font.get_init():
        pygame.font.init()
    surface = pygame.display.get_surface()
    is_full = surface is not None and bool(surface.get_flags() & pygame.FULLSCREEN)
    if surface is None or is_full != fullscreen or (not fullscreen and surface.get_size() != size):
        if fullscreen:
            surface = pygame.display.set_mode((0, 0), pygame.FULLSCREEN)
        else:
            surface = pygame.display.set_mode(size)
    if pygame.display.get_caption()[:1] != (title,):
        pygame.display.set_caption(title)
    return surface, created


def pointer_position(event: Any, surface_size: tuple[int, int]) -> tuple[float, float] | None:
    """The pixel position of a primary click or touch, or None for other events.

    Touch (``FINGERDOWN``, normalised coordinates) is scaled to pixels; the
    mouse clicks SDL synthesises from touches are ignored, so one tap counts once.
    """
    import pygame

    if event.type == pygame.MOUSEBUTTONDOWN:
        if event.button != 1 or getattr(event, "touch", False):
            return None
        return float(event.pos[0]), float(event.pos[1])
    if event.type == pygame.FINGERDOWN:
        return event.x * surface_size[0], event.y * surface_size[1]
    return None


def drag_position(event: Any, surface_size: tuple[int, int]) -> tuple[float, float] | None:
    """The pixel position of a mouse drag (primary button held) or a moving touch, else None.

    As in :func:`pointer_position`, the mouse motion SDL synthesises from a
    touch is ignored (the finger's own motion event counts).
    """
    import pygame

    if event.type == pygame.MOUSEMOTION:
        if not event.buttons or not event.buttons[0] or getattr(event, "touch", False):
            return None
        return float(event.pos[0]), float(event.pos[1])
    if event.type == pygame.FINGERMOTION:
        return event.x * surface_size[0], event.y * surface_size[1]
    return None


def save_surface(surface: pygame.Surface, path: str | Path) -> Path:
    """Write ``surface`` to ``path`` (PNG by extension), creating parent folders."""
    import pygame

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pygame.image.save(surface, str(path))
    return path


def layout_row(x: int, y: int, width: int, height: int, n: int, gap: int) -> list[Rect]:
    """``n`` equal rectangles side by side in a row ``width`` pixels wide."""
    cell = (width - gap * (n - 1)) / n
    lefts = [x + i * (cell + gap) for i in range(n)]
    return [Rect(round(left), y, round(left + cell) - round(left), height) for left in lefts]  # no 1-px overlaps

