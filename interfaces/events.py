"""Event sinks: how devices report what happened without importing the study layer.

A sink is any callable ``sink(kind, **fields)``. The study layer passes its
append-only event log; tests pass an :class:`EventRecorder`. Event kinds and
their fields are listed in ``docs/data-format.md``.
"""

from __future__ import annotations

from typing import Any, Protocol

__all__ = ["EventRecorder", "EventSink", "null_sink"]


class EventSink(Protocol):
    """Receives one event: a kind (snake_case) and JSON-serialisable fields."""

    def __call__(self, kind: str, /, **fields: Any) -> None: ...


def null_sink(kind: str, /, **fields: Any) -> None:
    """An event sink that discards everything."""


class EventRecorder:
    """An in-memory event sink: ``events`` holds ``(kind, fields)`` in order."""

    def __init__(self) -> None:
        self.events: list[tuple[str, dict[str, Any]]] = []

    def __call__(self, kind: str, /, **fields: Any) -> None:
        self.events.append((kind, fields))

    def kinds(self) -> list[str]:
        """The kinds recorded so far, in order."""
        return [kind for kind, _ in self.events]

    def of_kind(self, kind: str) -> list[dict[str, Any]]:
        """The fields of every event of ``kind``, in order."""
        return [fields for k, fields in self.events if k == kind]
