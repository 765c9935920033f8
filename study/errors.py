"""Exception types of the study layer. Each refines the built-in it subclasses."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "CalibrationError",
    "ParticipantError",
    "ProtocolError",
    "RatingError",
    "SessionStateError",
    "StorageError",
    "StudyError",
]


class StudyError(RuntimeError):
    """Something in the study layer went wrong."""


class ProtocolError(ValueError):
    """A protocol file is missing a key, has an unknown one, or holds a value it must not.

    Attributes
    ----------
    problems : tuple of str
        Every problem found, one line each (the message names the first).
    """

    def __init__(self, message: str, *, problems: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.problems: tuple[str, ...] = tuple(problems) or (message,)


class ParticipantError(ValueError):
    """A participant ID is malformed, unknown, or already used."""


class SessionStateError(StudyError):
    """An event was sent to the session that its current state does not allow."""


class StorageError(StudyError, OSError):
    """Data could not be written (disk full, folder exists, permissions)."""


class RatingError(ValueError):
    """A questionnaire answer is missing or out of the scale."""


class CalibrationError(StudyError):
    """Calibration could not capture or train."""
