"""The experimenter console: a live pygame window of a running trial.

It shows the tactile skin as an unrolled 11 x 5 heat map, the classifier's
raw intent, the emitted intent and the output buffer, the commanded and
measured velocity, the robot's trail on the room map, the phase and the
elapsed time. Keys become :class:`ConsoleEvent` values that
:meth:`Console.update` returns (and passes to ``on_event``); the session acts
on them: SPACE is the emergency stop, which the session latches in the robot
link's safety gate.

Key map (the phase keys come from the protocol's ``[task].phase_keys``;
these are the pilot's)::

    SPACE   emergency stop              ConsoleEvent("estop")
    T       reached the table           ConsoleEvent("phase", "reached_table")
    B       picked up the bottle        ConsoleEvent("phase", "picked_bottle")
    R       returned to the start       ConsoleEvent("phase", "returned")
    ESC     abort the trial             ConsoleEvent("abort")
    (window closed)                     ConsoleEvent("estop"), then ConsoleEvent("abort")
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from interfaces.sdl_events import get_events
from study.live import ConsoleAction, ConsoleEvent, LiveSnapshot
from study.ui import draw
from study.ui.draw import Colour, Rect  # by name: the method Console.draw hides the module in annotations
from study.ui.room_map import MapTransform, footprint_corners, room_view
from study.ui.window import Window

__all__ = ["DEFAULT_PHASE_KEYS", "Console", "ConsoleEvent"]

#: phase -> pygame key name, as in the pilot protocol's ``[task].phase_keys``.
DEFAULT_PHASE_KEYS: dict[str, str] = {"reached_table": "t", "picked_bottle": "b", "returned": "r"}
_FIXED_KEYS: dict[str, tuple[ConsoleAction, str | None]] = {
    "space": (ConsoleAction.ESTOP, None), "escape": (ConsoleAction.ABORT, None)}

_KEY_HELP = {
    "estop": "emergency stop",
    "abort": "abort trial",
    "reached_table": "reached table",
    "picked_bottle": "picked up bottle",
    "returned": "returned",
}

_SHORT = {"turn_left": "L", "turn_right": "R", "speed_up": "UP", "stop": "S", "neutral": "N"}


def _colormap(name: str = "viridis") -> NDArray[np.uint8]:
    from matplotlib import colormaps

    return (colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255).astype(np.uint8)


class Console(Window):
    """The experimenter's live window.

    Parameters
    ----------
    room : mapping, object or RoomView
        The protocol's ``[room]`` table (see :func:`room_view`).
    max_linear, max_angular : float
        Full scale of the velocity gauges, m/s and rad/s (the condition's limits).
    phase_keys : mapping, optional
        Phase name -> pygame key name (the protocol's ``[task].phase_keys``);
        defaults to :data:`DEFAULT_PHASE_KEYS`. SPACE and ESC are reserved.
    on_event : callable, optional
        Called with each :class:`ConsoleEvent` as soon as :meth:`update` sees it.
    taxel_max : float, optional
        Pressure at the top of the colour scale; by default the highest value seen so far.
    footprint : (float, float), optional
        Robot length and width, m, for the map.
    size : (int, int)
        Window size, pixels, when not fullscreen.
    fullscreen : bool
        Fill the screen.
    title : str
        Window caption.
    phases : sequence of str
        The protocol's ``[task].phases``, in order, for the checklist.
    """

    def __init__(
        self,
        room: Mapping[str, Any] | Any,
        *,
        max_linear: float = 0.3,
        max_angular: float = 1.0,
        phase_keys: Mapping[str, str] | None = None,
        on_event: Callable[[ConsoleEvent], None] | None = None,
        taxel_max: float | None = None,
        footprint: Sequence[float] | None = None,
        size: tuple[int, int] = (1280, 800),
        fullscreen: bool = False,
        title: str = "Tac-Nav experimenter console",
        phases: Sequence[str] = ("start", "reached_table", "picked_bottle", "returned"),
    ) -> None:
        self.room = room_view(room, footprint)
        self.max_linear = float(max_linear)
        self.max_angular = float(max_angular)
        self.key_map = dict(_FIXED_KEYS)
        for phase, key in (DEFAULT_PHASE_KEYS if phase_keys is None else phase_keys).items():
            name = str(key).lower()
            if name in self.key_map:
                raise ValueError(
                    f"phase key {key!r} for {phase!r} is taken ({self.key_map[name][0]}); "
                    f"expected a key other than {sorted(self.key_map)}"
                )
            self.key_map[name] = (ConsoleAction.PHASE, phase)
        self.on_event = on_event
        self.taxel_max = taxel_max
        self.size = size
        self.fullscreen = fullscreen
        self.title = title
        self.phases = tuple(phases)
        self.last_event: tuple[ConsoleEvent, float] | None = None
        self.recent: deque[tuple[ConsoleEvent, float]] = deque(maxlen=8)
        self._peak = 1e-9
        self._lut = _colormap()
        self._surface: Any = None
        self._created = False

    def update(self, snapshot: LiveSnapshot) -> list[ConsoleEvent]:
        """Draw ``snapshot`` and return the experimenter's key events since the last call.

        Parameters
        ----------
        snapshot : LiveSnapshot
            The trial's state at this tick.

        Returns
        -------
        list of ConsoleEvent
            In the order the keys were pressed.
        """
        import pygame

        self.open()  # cheap when the window is already ours; takes it back after another screen
        events: list[ConsoleEvent] = []
        for event in get_events():
            if event.type == pygame.QUIT:
                events += [ConsoleEvent(ConsoleAction.ESTOP, None, "window"),
                           ConsoleEvent(ConsoleAction.ABORT, None, "window")]
            elif event.type == pygame.KEYDOWN:
                name = pygame.key.name(event.key)
                if name in self.key_map:
                    kind, value = self.key_map[name]
                    events.append(ConsoleEvent(kind, value, name))
        for console_event in events:
            self.last_event = (console_event, snapshot.elapsed_s)
            self.recent.append(self.last_event)
            if self.on_event is not None:
                self.on_event(console_event)
        self.draw(snapshot)
        return events

    # -- drawing ---------------------------------------------------------------

    def draw(self, snapshot: LiveSnapshot) -> None:
        """Draw one frame of ``snapshot`` and show it."""
        import pygame

        surface = self._surface
        width, height = surface.get_size()
        surface.fill(draw.BACKGROUND)
        unit = max(12, height // 40)  # base font size
        top = self._draw_header(surface, snapshot, unit)
        bottom = height - 2 * unit - 8
        col = (width - 4 * unit) // 3
        left = draw.Rect(unit, top + unit // 2, int(col * 0.8), bottom - top - unit)
        middle = draw.Rect(left.x + left.w + unit, left.y, int(col * 1.0), left.h)
        right = draw.Rect(middle.x + middle.w + unit, left.y, width - middle.x - middle.w - 2 * unit, left.h)
        for panel in (left, middle, right):
            pygame.draw.rect(surface, draw.PANEL, pygame.Rect(panel), border_radius=8)
        self._draw_skin(surface, snapshot.taxels, left, unit)
        y = self._draw_intents(surface, snapshot, middle, unit)
        y = self._draw_velocity(surface, snapshot, draw.Rect(middle.x, y, middle.w, middle.y + middle.h - y), unit)
        self._draw_phases(surface, snapshot.phase, draw.Rect(middle.x, y, middle.w, middle.y + middle.h - y), unit)
        self._draw_map(surface, snapshot, right, unit)
        self._draw_footer(surface, bottom, unit)
        pygame.display.flip()

    def _draw_header(self, surface: Any, snapshot: LiveSnapshot, unit: int) -> int:
        import pygame

        width = surface.get_width()
        bar_h = int(unit * 2.6)
        if snapshot.estop:
            pygame.draw.rect(surface, draw.BAD, (0, 0, width, bar_h))
            draw.draw_text(surface, "EMERGENCY STOP (latched)", (width // 2, bar_h // 2), int(unit * 1.8),
                           anchor="center")
            return bar_h
        who = f"sub-{snapshot.participant_id}" if snapshot.participant_id else "participant ?"
        label = f"{who} | {snapshot.condition or '?'}"
        draw.draw_text(surface, label, (unit, bar_h // 2), int(unit * 1.3), anchor="midleft")
        if snapshot.simulated:
            right = unit + draw.font(int(unit * 1.3)).size(label)[0]
            draw.draw_text(surface, "SIMULATED", (right + unit, bar_h // 2), int(unit * 1.1), draw.ACCENT,
                           anchor="midleft")
        draw.draw_text(surface, f"phase: {snapshot.phase}", (width // 2, bar_h // 2), int(unit * 1.6), draw.ACCENT,
                       anchor="center")
        minutes, seconds = divmod(max(0.0, snapshot.elapsed_s), 60.0)
        draw.draw_text(surface, f"{int(minutes):02d}:{seconds:04.1f}", (width - unit, bar_h // 2), int(unit * 1.8),
                       anchor="midright")
        return bar_h

    def _draw_skin(self, surface: Any, taxels: NDArray[np.float64], rect: Rect, unit: int) -> None:
        import pygame

        rows, cols = taxels.shape
        y = draw.draw_text(surface, "Tactile skin (unrolled)", (rect.x + unit, rect.y + unit // 2), unit)
        peak = float(np.max(taxels)) if taxels.size else 0.0
        self._peak = max(self._peak, peak)
        top = self.taxel_max if self.taxel_max is not None else self._peak
        avail_h = rect.y + rect.h - y - 4 * unit
        cell = max(4, min(avail_h // rows, (rect.w - 5 * unit) // cols))
        x0, y0 = rect.x + 2 * unit, y + unit // 2
        level = np.clip(np.nan_to_num(taxels) / max(top, 1e-9), 0.0, 1.0)
        rgb = self._lut[(level * 255).astype(int)]  # (rows, cols, 3)
        image = pygame.surfarray.make_surface(np.ascontiguousarray(rgb.transpose(1, 0, 2)))
        surface.blit(pygame.transform.scale(image, (cols * cell, rows * cell)), (x0, y0))
        for r in range(rows + 1):
            pygame.draw.line(surface, draw.BACKGROUND, (x0, y0 + r * cell), (x0 + cols * cell, y0 + r * cell))
        for c in range(cols + 1):
            pygame.draw.line(surface, draw.BACKGROUND, (x0 + c * cell, y0), (x0 + c * cell, y0 + rows * cell))
        small = max(10, int(unit * 0.75))
        for r in range(rows):
            draw.draw_text(surface, str(r), (x0 - 4, y0 + r * cell + cell // 2), small, draw.MUTED, anchor="midright")
        for c in range(cols):
            draw.draw_text(surface, str(c), (x0 + c * cell + cell // 2, y0 + rows * cell + 2), small, draw.MUTED,
                           anchor="midtop")
        # colour bar
        bar = draw.Rect(x0 + cols * cell + unit, y0, max(8, unit // 2), rows * cell)
        ramp = self._lut[::-1][None, :, :].repeat(2, axis=0)  # (2, 256, 3): top is high
        surface.blit(pygame.transform.scale(pygame.surfarray.make_surface(ramp), (bar.w, bar.h)), (bar.x, bar.y))
        draw.draw_text(surface, f"{top:.2g}", (bar.x + bar.w + 3, bar.y), small, draw.MUTED)
        draw.draw_text(surface, "0", (bar.x + bar.w + 3, bar.y + bar.h), small, draw.MUTED, anchor="bottomleft")
        note_y = y0 + rows * cell + small + 6
        note = f"rows around (wrap 10-0), cols along axis; max {peak:.2f}, sum {float(np.sum(taxels)):.2f}"
        draw.draw_text(surface, note, (rect.x + unit, note_y), small, draw.MUTED, width=rect.w - 2 * unit)

    def _draw_intents(self, surface: Any, snapshot: LiveSnapshot, rect: Rect, unit: int) -> int:
        import pygame

        x = rect.x + unit
        y = draw.draw_text(surface, "Intent", (x, rect.y + unit // 2), unit)
        for label, intent in (("raw", snapshot.raw_intent), ("emitted", snapshot.emitted_intent)):
            name = intent.value if intent is not None else "-"
            colour = draw.INTENT_COLOURS.get(name, draw.MUTED)
            draw.draw_text(surface, label, (x, y + unit // 2), unit, draw.MUTED)
            box = draw.Rect(x + 5 * unit, y, rect.w - 7 * unit, int(unit * 2))
            pygame.draw.rect(surface, colour, pygame.Rect(box), border_radius=6)
            draw.draw_text(surface, name.replace("_", " "), (box.x + box.w // 2, box.y + box.h // 2),
                           int(unit * 1.4), anchor="center")
            y += int(unit * 2.5)
        draw.draw_text(surface, "buffer (oldest first)", (x, y + unit // 4), int(unit * 0.8), draw.MUTED)
        y += int(unit * 1.4)
        slots = max(7, len(snapshot.buffer))
        for cell, intent in zip(draw.layout_row(x, y, rect.w - 2 * unit, int(unit * 1.8), slots, 4),
                                list(snapshot.buffer) + [None] * (slots - len(snapshot.buffer)), strict=True):
            fill = draw.INTENT_COLOURS[intent.value] if intent is not None else draw.BUTTON
            pygame.draw.rect(surface, fill, pygame.Rect(cell), border_radius=4)
            if intent is not None:
                draw.draw_text(surface, _SHORT[intent.value], (cell.x + cell.w // 2, cell.y + cell.h // 2),
                               int(unit * 0.9), anchor="center")
        y += int(unit * 2.2)
        legend = "  ".join(f"{short}={name.replace('_', ' ')}" for name, short in _SHORT.items())
        return draw.draw_text(surface, legend, (x, y), int(unit * 0.7), draw.MUTED, width=rect.w - 2 * unit) + unit

    def _draw_velocity(self, surface: Any, snapshot: LiveSnapshot, rect: Rect, unit: int) -> int:
        x = rect.x + unit
        y = draw.draw_text(surface, "Velocity: commanded / measured", (x, rect.y), unit)
        measured = snapshot.measured
        rows = (
            ("linear", "m/s", snapshot.commanded.linear, None if measured is None else measured.linear,
             self.max_linear),
            ("angular", "rad/s", snapshot.commanded.angular, None if measured is None else measured.angular,
             self.max_angular),
        )
        bar_w = rect.w - 2 * unit
        for name, units, commanded, actual, full in rows:
            actual_text = "-" if actual is None else f"{actual:+.3f}"
            y = draw.draw_text(surface, f"{name}  cmd {commanded:+.3f}  meas {actual_text} {units}",
                               (x, y + unit // 3), int(unit * 0.9))
            for value, colour in ((commanded, draw.ACCENT), (actual, draw.GOOD)):
                y = self._gauge(surface, draw.Rect(x, y + 3, bar_w, int(unit * 0.8)), value, full, colour)
        return draw.draw_text(surface, "yellow = commanded, green = measured; centre = 0, ends = condition limit",
                              (x, y + unit // 2), int(unit * 0.7), draw.MUTED, width=bar_w) + unit

    def _draw_phases(self, surface: Any, phase: str, rect: Rect, unit: int) -> None:
        keys = {value: name.upper() for name, (kind, value) in self.key_map.items() if kind == "phase"}
        reached = self.phases.index(phase) if phase in self.phases else -1
        y = draw.draw_text(surface, "Task phases", (rect.x + unit, rect.y), unit)
        for index, name in enumerate(self.phases):
            done = index <= reached
            mark = "[x]" if done else "[ ]"
            key = f"  (key {keys[name]})" if name in keys else ""
            colour = draw.ACCENT if index == reached else (draw.TEXT if done else draw.MUTED)
            y = draw.draw_text(surface, f"{mark} {name.replace('_', ' ')}{key}", (rect.x + unit, y + unit // 4),
                               int(unit * 0.95), colour)

    @staticmethod
    def _gauge(surface: Any, rect: Rect, value: float | None, full: float, colour: Colour) -> int:
        import pygame

        pygame.draw.rect(surface, draw.BUTTON, pygame.Rect(rect))
        mid = rect.x + rect.w // 2
        if value is not None and math.isfinite(value) and full > 0:
            frac = max(-1.0, min(1.0, value / full))
            end = mid + round(frac * rect.w / 2)
            pygame.draw.rect(surface, colour, pygame.Rect(min(mid, end), rect.y, abs(end - mid) or 1, rect.h))
        pygame.draw.line(surface, draw.TEXT, (mid, rect.y - 2), (mid, rect.y + rect.h + 1))
        return rect.y + rect.h

    def _draw_map(self, surface: Any, snapshot: LiveSnapshot, rect: Rect, unit: int) -> None:
        import pygame

        room = self.room
        y = draw.draw_text(surface, "Room (x right, y up)", (rect.x + unit, rect.y + unit // 2), unit)
        area = draw.Rect(rect.x + unit // 2, y, rect.w - unit, rect.y + rect.h - y - 3 * unit)
        to_px = MapTransform.fit(room.size, area)
        area = area._replace(h=round(room.size[1] * to_px.scale) + 20)
        x0, y0 = to_px(0.0, room.size[1])
        x1, y1 = to_px(room.size[0], 0.0)
        pygame.draw.rect(surface, (44, 48, 60), (x0, y0, x1 - x0, y1 - y0))
        pygame.draw.rect(surface, draw.MUTED, (x0, y0, x1 - x0, y1 - y0), width=2)
        for xa, ya, xb, yb in room.obstacles:
            (ax, ay), (bx, by) = to_px(xa, yb), to_px(xb, ya)
            pygame.draw.rect(surface, (120, 124, 136), (ax, ay, bx - ax, by - ay))
        for (cx, cy), radius, colour, label in (
            (room.start[:2], room.start_radius, draw.GOOD, "start"),
            (room.table_stop, room.table_radius, draw.SELECTED, "table"),
        ):
            centre = to_px(cx, cy)
            pygame.draw.circle(surface, colour, centre, max(2, round(radius * to_px.scale)), width=3)
            draw.draw_text(surface, label, (centre[0], centre[1] - round(radius * to_px.scale) - 2),
                           int(unit * 0.8), colour, anchor="midbottom")
        points = [to_px(p.x, p.y) for p in snapshot.trail]
        if len(points) >= 2:
            pygame.draw.lines(surface, draw.ACCENT, False, points, width=3)
        last = snapshot.trail[-1] if snapshot.trail else None
        pose = snapshot.measured.pose if snapshot.measured is not None else last
        text = "pose: -"
        if pose is not None:
            corners = [to_px(*c) for c in footprint_corners((pose[0], pose[1], pose[2]), room.footprint)]
            pygame.draw.polygon(surface, draw.TEXT, corners)
            nose = to_px(pose[0] + 0.3 * math.cos(pose[2]), pose[1] + 0.3 * math.sin(pose[2]))
            pygame.draw.line(surface, draw.BAD, to_px(pose[0], pose[1]), nose, width=3)
            text = f"pose: x {pose[0]:.2f} m  y {pose[1]:.2f} m  yaw {math.degrees(pose[2]):.0f} deg"
        y = draw.draw_text(surface, text, (rect.x + unit, area.y + area.h + unit // 2), int(unit * 0.9))
        y = draw.draw_text(surface, "Experimenter keys (newest last)", (rect.x + unit, y + unit), unit)
        for event, at in self.recent:
            colour = draw.BAD if event.kind == "estop" else draw.TEXT
            y = draw.draw_text(surface, f"{at:7.1f} s  {event.key.upper():7s} {event.value or event.kind}",
                               (rect.x + unit, y + 2), int(unit * 0.9), colour)

    def _draw_footer(self, surface: Any, y: int, unit: int) -> None:
        width = surface.get_width()
        keys = "   ".join(
            f"{name.upper()} {_KEY_HELP.get(value or kind, value or kind)}"
            for name, (kind, value) in self.key_map.items()
        )
        draw.draw_text(surface, keys, (unit, y), int(unit * 0.9), draw.MUTED)
        if self.last_event is not None:
            event, at = self.last_event
            what = event.value or event.kind
            draw.draw_text(surface, f"last: {event.key.upper()} -> {what} at {at:.1f} s", (width - unit, y),
                           int(unit * 0.9), draw.ACCENT, anchor="topright")
