"""A per-session log file in the participant's folder: INFO and above, ISO 8601 UTC time stamps.

While :func:`session_log` is active, every log record of the platform
(``study``, ``interfaces``, ``analysis``, ``tacnav``) at INFO or above is
appended to ``sub-<ID>/sub-<ID>_session.log``, one line each::

    2026-12-16T14:03:07.412Z INFO study.runner: resuming P01 in state running (condition tactile)

The console keeps its own level (``tacnav -v``); a resumed session appends to
the same file.
"""

from __future__ import annotations

import datetime as dt
import logging
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["LOGGERS", "IsoFormatter", "session_log"]

#: The loggers whose records go to the session's file.
LOGGERS = ("study", "interfaces", "analysis", "tacnav")


class IsoFormatter(logging.Formatter):
    """``<ISO 8601 UTC, ms> <LEVEL> <logger>: <message>``."""

    def __init__(self) -> None:
        super().__init__("%(asctime)s %(levelname)s %(name)s: %(message)s")

    def formatTime(self, record: logging.LogRecord, datefmt: str | None = None) -> str:  # noqa: N802 - logging's name
        stamp = dt.datetime.fromtimestamp(record.created, dt.timezone.utc).isoformat(timespec="milliseconds")
        return stamp.replace("+00:00", "Z")


@contextmanager
def session_log(path: Path) -> Iterator[Path]:
    """Append the platform's INFO-and-above records to ``path`` while the block runs."""
    handler = logging.FileHandler(path, mode="a", encoding="utf-8")
    handler.setLevel(logging.INFO)
    handler.setFormatter(IsoFormatter())
    loggers = [logging.getLogger(name) for name in LOGGERS]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.addHandler(handler)
        if logger.getEffectiveLevel() > logging.INFO:
            logger.setLevel(logging.INFO)  # records reach the file; the console's handler keeps its own level
    try:
        yield path
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.removeHandler(handler)
            logger.setLevel(level)
        handler.close()
