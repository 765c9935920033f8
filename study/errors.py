"""Exception types of the study layer. Each refines the built-in it subclasses."""

from __future__ import annotations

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
    """A protocol file is missing a key or holds a value of the wrong kind."""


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
