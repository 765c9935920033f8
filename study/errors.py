"""Exception types of the study layer. Each refines the built-in it subclasses."""

from __future__ import annotations

from collections.abc import Sequence

from interfaces.errors import ConfigurationError, DeviceError

__all__ = [
    "CalibrationError",
    "DataRefusalError",
    "PreflightError",
    "ParticipantError",
    "ParticipantExistsError",
    "ParticipantWithdrawnError",
    "ProtocolError",
    "RatingError",
    "SessionStateError",
    "StorageError",
    "StudyError",
    "UsageError",
]


class StudyError(RuntimeError):
    """Something in the study layer went wrong."""


class UsageError(ValueError):
    """Command-line options that do not go together, or a bad option value."""


class ProtocolError(ConfigurationError):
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


class DataRefusalError(StorageError):
    """Refused: the action would overwrite, mix or delete recorded data."""


class ParticipantExistsError(ParticipantError, DataRefusalError):
    """The participant (or their calibration) is already recorded: it is never overwritten."""


class ParticipantWithdrawnError(ParticipantError, DataRefusalError):
    """The participant withdrew: their data is kept and their session is not continued."""


class PreflightError(DeviceError):
    """A device a session needs failed its preflight (nothing was registered).

    Attributes
    ----------
    report : study.preflight.PreflightReport
        Every check, passed or not.
    """

    def __init__(self, message: str, report: object = None) -> None:
        super().__init__(message)
        self.report = report


class RatingError(ValueError):
    """A questionnaire answer is missing or out of the scale."""


class CalibrationError(StudyError):
    """Calibration could not capture or train."""
