"""When a participant's voice enrolment fails: bounded retries, then the fixed thresholds, and the record of it.

:func:`enrol_with_retries` tries an enrolment at most a given number of times;
after the last failure it returns :class:`FixedThresholdsUsed`, which a
session logs and saves where the enrolment would have been
(``study/voice_enrolment.py``), so the data say which thresholds the voice
trial had. :func:`enrolment_from_dict` reads either kind of file.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from interfaces.errors import RecognizerError
from interfaces.voice.decision import Thresholds
from interfaces.voice.enrolment import FIXED_THRESHOLDS, FORMAT, VoiceEnrolment

__all__ = ["FixedThresholdsUsed", "enrol_with_retries", "enrolment_from_dict"]


@dataclass(frozen=True, slots=True)
class FixedThresholdsUsed:
    """The record that a participant's enrolment failed every attempt and the fixed thresholds were used.

    Attributes
    ----------
    attempts : int
        Enrolments tried.
    failures : tuple of str
        Why each failed (what it heard), in order.
    thresholds : Thresholds
        The fixed thresholds used instead.
    """

    attempts: int
    failures: tuple[str, ...]
    thresholds: Thresholds

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict, saved where the enrolment would have been."""
        t = self.thresholds
        return {"format": FORMAT, "thresholds_used": FIXED_THRESHOLDS, "attempts": self.attempts,
                "failures": list(self.failures),
                "fixed": {"min_confidence_move": t.min_confidence_move, "min_confidence_stop": t.min_confidence_stop,
                          "min_margin_move": t.min_margin_move}}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FixedThresholdsUsed:
        """Rebuild from :meth:`to_dict`'s output.

        Raises
        ------
        ValueError
            Naming the bad field and what was expected.
        """
        try:
            attempts = d["attempts"]
            if isinstance(attempts, bool) or not isinstance(attempts, int) or attempts < 1:
                raise ValueError(f"attempts = {attempts!r}: expected a whole number >= 1")
            return cls(attempts, tuple(str(f) for f in d["failures"]), Thresholds(**d["fixed"]))
        except KeyError as exc:
            raise ValueError(f"voice enrolment record: missing field {exc.args[0]!r}") from exc
        except (TypeError, ValueError) as exc:
            raise ValueError(f"voice enrolment record: {exc}") from exc


def enrolment_from_dict(d: Mapping[str, Any]) -> VoiceEnrolment | FixedThresholdsUsed:
    """An enrolment file's content: the participant's enrolment, or the record that the fixed thresholds were used."""
    if d.get("thresholds_used") == FIXED_THRESHOLDS:
        return FixedThresholdsUsed.from_dict(d)
    return VoiceEnrolment.from_dict(d)


def enrol_with_retries(
    attempt: Callable[[], VoiceEnrolment],
    *,
    attempts: int,
    fixed: Thresholds,
    on_failure: Callable[[int, RecognizerError], None],
) -> VoiceEnrolment | FixedThresholdsUsed:
    """Enrol, at most ``attempts`` times; after that many failures, the record that the fixed thresholds are used.

    Parameters
    ----------
    attempt : callable
        Records and fits one enrolment (e.g. :func:`record_enrolment`);
        raises :class:`~interfaces.errors.RecognizerError` when it fails.
    attempts : int
        Most enrolments tried (>= 1).
    fixed : Thresholds
        The thresholds used when every attempt failed.
    on_failure : callable
        ``on_failure(attempt_number, error)`` after each failed attempt (1-based):
        report it, and before another attempt let the participant get ready.
    """
    if isinstance(attempts, bool) or not isinstance(attempts, int) or attempts < 1:
        raise ValueError(f"attempts = {attempts!r}: expected a whole number >= 1")
    failures = []
    for number in range(1, attempts + 1):
        try:
            return attempt()
        except RecognizerError as exc:
            failures.append(str(exc))
            on_failure(number, exc)
    return FixedThresholdsUsed(attempts, tuple(failures), fixed)
