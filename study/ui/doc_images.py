"""The screenshots in ``docs/img``, drawn from fixed scenes: ``python -m study.ui docs-images --out docs/img``.

Each scene is made up and fixed (a tactile trial in the pilot room, a
questionnaire part-answered, the NASA-TLX scale line and a pairwise comparison
of ``protocols/nasa-tlx.toml``), so an image changes only when its screen does.
The tests draw them under a temporary folder and compare them with the
committed files; after changing a screen on purpose, regenerate them with the
command above and look at them before committing.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from interfaces.types import Intent, OdometrySample, Pose2D, Velocity
from study.live import LiveSnapshot

__all__ = ["DOC_IMAGES", "example_snapshot", "save_doc_images"]

CONSOLE_SIZE = (1280, 800)
QUESTIONNAIRE_SIZE = (1024, 768)


def example_snapshot(**overrides: Any) -> LiveSnapshot:
    """A tactile trial 83 s in, on the pilot route through the passage to the table.

    Keyword arguments replace fields of the :class:`~study.live.LiveSnapshot`.
    """
    taxels = np.zeros((11, 5))
    taxels[2:5, 1:4] = 0.6
    taxels[3, 2] = 1.0
    # The pilot route: start -> through the passage -> the table, 0.1 m apart.
    route = np.array([[6.2, 1.0], [4.4, 2.25], [2.6, 2.25], [1.4, 1.2]])
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route, axis=0).T))])
    s = np.arange(0.0, along[-1], 0.1)
    xs, ys = np.interp(s, along, route[:, 0]), np.interp(s, along, route[:, 1])
    yaws = np.arctan2(np.gradient(ys), np.gradient(xs))
    trail = tuple(Pose2D(float(x), float(y), float(yaw)) for x, y, yaw in zip(xs, ys, yaws, strict=True))
    fields: dict[str, Any] = dict(
        elapsed_s=83.4, phase="start", condition="tactile", participant_id="P01", taxels=taxels,
        raw_intent=Intent.TURN_LEFT, emitted_intent=Intent.SPEED_UP,
        buffer=(Intent.SPEED_UP,) * 4 + (Intent.TURN_LEFT,) * 2 + (Intent.NEUTRAL,),
        commanded=Velocity(0.12, 0.05),
        measured=OdometrySample(83.4, *trail[-1], 0.11, 0.04), trail=trail, simulated=True,
    )
    fields.update(overrides)
    return LiveSnapshot(**fields)


def _console(protocol: Mapping[str, Any], path: Path) -> Path:
    """The console just after the experimenter pressed T (reached the table)."""
    import pygame

    from study.ui.console import Console

    task = protocol["task"]
    console = Console(protocol["room"], footprint=protocol["robot"]["footprint"], phase_keys=task["phase_keys"],
                      phases=task["phases"], max_linear=0.15, max_angular=0.15, size=CONSOLE_SIZE).open()
    try:
        key = pygame.key.key_code(task["phase_keys"]["reached_table"])
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=0, unicode="", scancode=0))
        console.update(example_snapshot(elapsed_s=61.2))
        console.update(example_snapshot(phase="reached_table"))  # the session applies the phase by the next tick
        return console.save_screenshot(path)
    finally:
        console.close()


def _questionnaire(protocol: Mapping[str, Any], path: Path, *, one_at_a_time: bool) -> Path:
    """One item per page (the first answered 6, the second being answered 4), or all items, four answered."""
    from study.ui.questionnaire import QuestionnaireWindow

    spec = protocol["questionnaire"]
    subtitle = "Condition: tactile (1 of 3)" if one_at_a_time else "Condition: tactile"
    window = QuestionnaireWindow(spec["items"], spec["scale"], one_at_a_time=one_at_a_time,
                                 instructions=spec["instructions"], subtitle=subtitle, size=QUESTIONNAIRE_SIZE)
    window.open()
    try:
        if one_at_a_time:
            for key in ("6", "enter", "4"):
                window.state.press(key)
        else:
            for index, value in enumerate((2, 9, 4, 7)):
                window.state.rate(value, index)
        window.draw()
        return window.save_screenshot(path)
    finally:
        window.close()


def _tlx_questionnaire() -> Any:
    """The questionnaire of ``protocols/nasa-tlx.toml`` (the standard NASA-TLX, whatever the docs' protocol)."""
    from study.protocol import PROTOCOLS_DIR, load_protocol

    return load_protocol(PROTOCOLS_DIR / "nasa-tlx.toml").questionnaire


def _tlx_scale(protocol: Mapping[str, Any], path: Path) -> Path:
    """The TLX scale line after all trials: three subscales answered, Performance being answered 25."""
    from study.ui.questionnaire import QuestionnaireWindow

    window = QuestionnaireWindow.from_spec(_tlx_questionnaire(), subtitle="Condition: tactile (the first of the 3 "
                                           "you used)", size=QUESTIONNAIRE_SIZE)
    window.open()
    try:
        for key in ("4", "0", "enter", "1", "5", "enter", "3", "0", "enter", "2", "5"):
            window.state.press(key)
        window.draw()
        return window.save_screenshot(path)
    finally:
        window.close()


def _tlx_pairs(protocol: Mapping[str, Any], path: Path) -> Path:
    """The third of the 15 pairwise comparisons (the first two answered with the left card)."""
    from study.ui.pairwise import PairwiseWindow

    window = PairwiseWindow(_tlx_questionnaire().tlx_subscales, subtitle="Condition: tactile",
                            size=QUESTIONNAIRE_SIZE)
    window.open()
    try:
        for key in ("1", "1"):
            window.press(key)
        window.draw()
        return window.save_screenshot(path)
    finally:
        window.close()


#: File name in docs/img -> function drawing it from a parsed protocol into a path.
DOC_IMAGES: dict[str, Callable[[Mapping[str, Any], Path], Path]] = {
    "console.png": _console,
    "questionnaire.png": lambda protocol, path: _questionnaire(protocol, path, one_at_a_time=True),
    "questionnaire-all.png": lambda protocol, path: _questionnaire(protocol, path, one_at_a_time=False),
    "questionnaire-tlx.png": _tlx_scale,
    "tlx-pairs.png": _tlx_pairs,
}


def save_doc_images(out_dir: str | Path, protocol: Mapping[str, Any]) -> list[Path]:
    """Draw every image of :data:`DOC_IMAGES` into ``out_dir`` (created if missing).

    Parameters
    ----------
    out_dir : path
        Where the PNGs go (``docs/img`` to update the docs).
    protocol : mapping
        A parsed protocol file (the pilot's for the docs): room, robot, task, questionnaire.

    Returns
    -------
    list of Path
        The files written, in :data:`DOC_IMAGES` order.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [draw(protocol, out / name) for name, draw in DOC_IMAGES.items()]
