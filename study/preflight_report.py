"""What a preflight reports: one :class:`CheckResult` per device, gathered in a :class:`PreflightReport`.

Values only, shared by the checks (:mod:`study.preflight_checks`) and the
runner that gathers them (:mod:`study.preflight`, which re-exports them).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["FAIL", "PASS", "WARN", "CheckResult", "PreflightReport"]

PASS, WARN, FAIL = "pass", "warn", "fail"


@dataclass(frozen=True, slots=True)
class CheckResult:
    """One device's preflight.

    Attributes
    ----------
    name : str
        "robot", "sensor", "joystick", "microphone", "display" or "disk".
    status : {"pass", "warn", "fail"}
        ``warn`` does not stop a session (e.g. a dead taxel, SDL's dummy display).
    summary : str
        One line for the table: what was measured, or what to check.
    figures : mapping
        The measured values (recorded in the session's provenance).
    """

    name: str
    status: str
    summary: str
    figures: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "status": self.status, "summary": self.summary, "figures": dict(self.figures)}


@dataclass(frozen=True, slots=True)
class PreflightReport:
    """Every check of one preflight, in table order."""

    checks: tuple[CheckResult, ...]

    @property
    def ok(self) -> bool:
        """True when no check failed (warnings allowed)."""
        return all(c.status != FAIL for c in self.checks)

    @property
    def failed(self) -> list[CheckResult]:
        return [c for c in self.checks if c.status == FAIL]

    def get(self, name: str) -> CheckResult | None:
        return next((c for c in self.checks if c.name == name), None)

    def to_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "checks": [c.to_dict() for c in self.checks]}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, default=str)

    def table(self) -> str:
        """The checks as a plain-text table (one row each, then a verdict line)."""
        width = max(len(c.name) for c in self.checks)
        lines = [f"{'check'.ljust(width)}  status  details"]
        lines += [f"{c.name.ljust(width)}  {c.status.upper().ljust(6)}  {c.summary}" for c in self.checks]
        verdict = "preflight: all checks passed" if self.ok else (
            "preflight FAILED: " + ", ".join(c.name for c in self.failed))
        return "\n".join([*lines, verdict])

    def one_line(self) -> str:
        """The failures in one line (for the error a session prints)."""
        return "; ".join(f"{c.name}: {c.summary}" for c in self.failed)
