"""The NASA-TLX pairwise comparisons: which of two subscales contributed more to the workload.

After rating a condition the participant sees every pair of the TLX
subscales once (15 for six), in a shuffled order with a shuffled side, and
taps the one that mattered more; each choice moves to the next pair, Back
returns to the previous one. A subscale's weight is how often it was picked
(``analysis.tlx``). :class:`PairwiseState` holds the rules (plain values
in, the choices out); :class:`PairwiseWindow` draws it with pygame.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any, NamedTuple

from study.errors import ProtocolError
from study.protocol import QuestionnaireItem
from study.tlx_pairs import PairChoice, pair_sequence
from study.ui import draw
from study.ui.draw import Rect
from study.ui.window import AnswerScreen

__all__ = ["PAIRWISE_QUESTION", "PairChoice", "PairwiseAborted", "PairwiseState", "PairwiseWindow", "pair_layout"]

log = logging.getLogger(__name__)

PAIRWISE_QUESTION = "Which of the two contributed more to your workload with the control method named at the top?"


class PairwiseAborted(RuntimeError):
    """The window was closed (or Escape pressed) before every pair was answered."""


class PairwiseState:
    """The comparisons' order and the participant's choices.

    Parameters
    ----------
    subscales : sequence of QuestionnaireItem
        The TLX subscales (key, label, definition), at least two.
    pairs : sequence of (str, str), optional
        The pairs in the order and sides to show
        (:func:`study.tlx_pairs.pair_sequence`); default that of ``seed``.
    seed : int or str
        Fixes the shuffled order and sides when ``pairs`` is not given.

    Notes
    -----
    Keys (as :meth:`press` takes them): "left" or "1" picks the left
    (first) subscale, "right" or "2" the right one, "back" returns to the
    previous pair.
    """

    def __init__(
        self, subscales: Sequence[QuestionnaireItem], pairs: Sequence[tuple[str, str]] | None = None,
        *, seed: int | str = 0,
    ) -> None:
        keys = [s.key for s in subscales]
        if len(keys) < 2 or len(set(keys)) != len(keys):
            raise ProtocolError(f"TLX subscales {keys!r}: expected two or more distinct items for pairwise weights")
        self.subscales = {s.key: s for s in subscales}
        self.pairs: list[tuple[str, str]] = list(pairs) if pairs is not None else pair_sequence(keys, seed)
        unknown = sorted({k for pair in self.pairs for k in pair} - set(keys))
        if unknown:
            raise ProtocolError(f"pairwise comparison of {unknown!r}: expected subscales of {keys!r}")
        self.choices: list[str | None] = [None] * len(self.pairs)
        self.current = 0

    @property
    def done(self) -> bool:
        """True once every pair has a choice."""
        return all(c is not None for c in self.choices)

    @property
    def result(self) -> list[PairChoice] | None:
        """The choices in the order shown, once every pair is answered."""
        if not self.done:
            return None
        return [
            PairChoice(i + 1, a, b, str(c)) for i, ((a, b), c) in enumerate(zip(self.pairs, self.choices, strict=True))
        ]

    def choose(self, side: int) -> None:
        """Pick side 0 (left, first) or 1 (right, second) of the current pair and go to the next."""
        if self.done or side not in (0, 1):
            return
        self.choices[self.current] = self.pairs[self.current][side]
        if self.current < len(self.pairs) - 1:
            self.current += 1

    def back(self) -> None:
        """Return to the previous pair (its choice is kept until changed)."""
        if not self.done:
            self.current = max(0, self.current - 1)

    def press(self, key: str) -> None:
        """Handle a key by name: "left"/"1", "right"/"2", "back"."""
        if key in ("left", "1"):
            self.choose(0)
        elif key in ("right", "2"):
            self.choose(1)
        elif key == "back":
            self.back()


class _Target(NamedTuple):
    rect: Rect
    action: str  # "left", "right", "back"


def pair_layout(size: tuple[int, int], *, can_go_back: bool) -> list[_Target]:
    """The two cards side by side and, after the first pair, a Back button (pixels)."""
    width, height = size
    margin = width // 20
    gap = width // 25
    card_w = (width - 2 * margin - gap) // 2
    top, card_h = int(height * 0.2), int(height * 0.58)
    targets = [
        _Target(Rect(margin, top, card_w, card_h), "left"),
        _Target(Rect(margin + card_w + gap, top, card_w, card_h), "right"),
    ]
    if can_go_back:
        targets.append(_Target(Rect(margin, height - height // 10 - margin // 2, width // 4, height // 10), "back"))
    return targets


class PairwiseWindow(AnswerScreen):
    """The comparisons in a pygame window (mouse, touch or keys).

    Parameters
    ----------
    subscales : sequence of QuestionnaireItem
        The TLX subscales.
    pairs : sequence of (str, str), optional
        The pairs in the order to show; default the order of ``seed``.
    seed : int or str
        Order of the pairs (see :class:`PairwiseState`).
    subtitle : str
        Shown at the top (e.g. "Condition: tactile").
    size, fullscreen :
        As for the questionnaire.
    """

    def __init__(
        self,
        subscales: Sequence[QuestionnaireItem],
        pairs: Sequence[tuple[str, str]] | None = None,
        *,
        seed: int | str = 0,
        subtitle: str = "",
        size: tuple[int, int] = (1024, 768),
        fullscreen: bool = False,
    ) -> None:
        self.state = PairwiseState(subscales, pairs, seed=seed)
        self.subtitle = subtitle
        self.size = size
        self.fullscreen = fullscreen
        self.title = "Tac-Nav"
        self.aborted = False

    def press(self, name: str) -> None:
        self.state.press(name)

    def pointer(self, event: Any, size: tuple[int, int]) -> None:
        point = draw.pointer_position(event, size)
        if point is None:
            return
        for target in pair_layout(size, can_go_back=self.state.current > 0):
            if target.rect.contains(*point):
                self.state.press(target.action)
                return

    def answer(self) -> list[PairChoice] | None:
        return self.state.result

    def aborted_error(self) -> Exception:
        answered = sum(c is not None for c in self.state.choices)
        return PairwiseAborted(f"pairwise comparisons closed after {answered} of {len(self.state.pairs)} pairs")

    def run(self, *, fps: float = 30.0, timeout_s: float | None = None) -> list[PairChoice]:
        """Show the pairs until every one is answered.

        Raises
        ------
        PairwiseAborted
            On Escape, a closed window or the timeout.
        """
        result: list[PairChoice] = self._run(fps, timeout_s)
        log.info("pairwise comparisons submitted: %s", [c.chosen for c in result])
        return result

    def draw(self) -> None:
        """Draw the current pair (or the thank-you once all are answered)."""
        import pygame

        surface = self._surface
        surface.fill(draw.BACKGROUND)
        width, height = surface.get_size()
        small = max(16, height // 30)
        draw.draw_text(surface, f"Workload comparisons  {self.subtitle}".strip(), (width // 20, height // 40), small,
                       draw.MUTED)
        if self.state.done:
            draw.draw_text(surface, "Thank you!", (width // 2, height // 2), height // 8, anchor="center")
            pygame.display.flip()
            return
        n = len(self.state.pairs)
        draw.draw_text(surface, f"Pair {self.state.current + 1} of {n}", (width - width // 20, height // 40), small,
                       draw.MUTED, anchor="topright")
        draw.draw_text(surface, PAIRWISE_QUESTION, (width // 20, int(height * 0.09)), height // 22,
                       width=width - width // 10)
        pair = self.state.pairs[self.state.current]
        chosen = self.state.choices[self.state.current]
        targets = pair_layout((width, height), can_go_back=self.state.current > 0)
        for key, target in zip(pair, targets, strict=False):
            item = self.state.subscales[key]
            fill = draw.SELECTED if chosen == key else draw.BUTTON
            box = pygame.Rect(target.rect)
            pygame.draw.rect(surface, fill, box, border_radius=max(6, box.h // 20))
            pad = box.w // 14
            y = draw.draw_text(surface, item.label, (box.x + pad, box.y + pad), height // 16, draw.ACCENT,
                               width=box.w - 2 * pad)
            draw.draw_text(surface, item.definition or item.text, (box.x + pad, y + pad // 2), height // 28,
                           width=box.w - 2 * pad)
        if len(targets) > 2:
            draw.draw_button(surface, targets[2].rect, "< Back", size=height // 22)
        pygame.display.flip()
