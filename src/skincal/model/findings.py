"""Findings: problems found in reference files, collected rather than raised (like a linter)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum


class Severity(StrEnum):
    ERROR = "error"
    WARNING = "warning"
    INFO = "info"


@dataclass(frozen=True)
class Finding:
    """One problem: which ``check`` found it, on which ``triangles`` (module ids), and why.

    ``source`` names the file (or files) the finding is about.
    """

    severity: Severity
    check: str
    message: str
    triangles: tuple[int, ...] = field(default_factory=tuple)
    source: str = ""

    def to_json(self) -> dict:
        return {
            "severity": self.severity.value,
            "check": self.check,
            "triangles": list(self.triangles),
            "message": self.message,
            "source": self.source,
        }
