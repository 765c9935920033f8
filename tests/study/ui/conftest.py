"""Fixtures for the pygame screens: a headless display, real posted events, PNG checks.

tests/conftest.py has already set SDL_VIDEODRIVER=dummy, so every window
here is a real pygame display surface without a screen.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pygame
import pytest

from interfaces.compat import tomllib

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def protocol() -> dict[str, Any]:
    """The pilot protocol as plain data."""
    with (ROOT / "protocols" / "pilot.toml").open("rb") as f:
        return tomllib.load(f)


@pytest.fixture
def display() -> Iterator[Any]:
    """A fresh headless display (1024 x 768) with an empty event queue; quit afterwards."""
    pygame.display.init()
    pygame.font.init()
    surface = pygame.display.set_mode((1024, 768))
    pygame.event.clear()
    yield surface
    pygame.display.quit()


class Events:
    """Posts real SDL events onto pygame's queue."""

    def key(self, key: int, unicode: str = "") -> None:
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=0, unicode=unicode, scancode=0))

    def keys(self, *keys: int) -> None:
        for key in keys:
            self.key(key)

    def click(self, x: float, y: float, button: int = 1) -> None:
        pos = (int(x), int(y))
        pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=pos, button=button, touch=False))
        pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONUP, pos=pos, button=button, touch=False))

    def tap(self, x: float, y: float, size: tuple[int, int]) -> None:
        """A touch at pixel (x, y), sent as SDL does: FINGERDOWN plus a synthesised mouse click."""
        fields = dict(touch_id=1, finger_id=0, x=x / size[0], y=y / size[1], dx=0.0, dy=0.0, pressure=1.0)
        pygame.event.post(pygame.event.Event(pygame.FINGERDOWN, **fields))
        pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, pos=(int(x), int(y)), button=1, touch=True))
        pygame.event.post(pygame.event.Event(pygame.FINGERUP, **fields))

    def close_window(self) -> None:
        pygame.event.post(pygame.event.Event(pygame.QUIT))


@pytest.fixture
def events() -> Events:
    return Events()


def _png_pixels(path: Path) -> np.ndarray:
    image = pygame.image.load(str(path))
    return np.transpose(pygame.surfarray.array3d(image), (1, 0, 2))


@pytest.fixture
def png_pixels():
    """Load a PNG as an (height, width, 3) uint8 array."""
    return _png_pixels


@pytest.fixture
def assert_png_content():
    """Check a screenshot exists, has the expected size and real drawn content."""

    def check(path: Path, size: tuple[int, int], min_colours: int = 20, min_drawn: float = 0.05) -> np.ndarray:
        assert path.is_file() and path.stat().st_size > 2000, path
        pixels = _png_pixels(path)
        assert pixels.shape == (size[1], size[0], 3)
        packed = pixels[::2, ::2].astype(np.uint32) @ np.array([1 << 16, 1 << 8, 1], dtype=np.uint32)
        colours = np.unique(packed)  # on every other pixel: np.unique of whole frames is slow
        assert len(colours) >= min_colours, f"only {len(colours)} colours in {path}"
        background = pixels[0, 0]
        drawn = np.any(pixels != background, axis=2).mean()
        assert drawn > min_drawn, f"only {drawn:.1%} of {path} differs from the background"
        return pixels

    return check
