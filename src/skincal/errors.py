"""The error hierarchy shared by every layer.

Library code raises these; the CLI turns them into one-line messages and exit code 2.
Each error names where the problem is (file, line, field) so the message alone is enough.
"""

from __future__ import annotations

from pathlib import Path


class SkincalError(Exception):
    """Base of every error skincal raises for bad input or a failed job."""

    def __init__(
        self,
        message: str,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        field: str | None = None,
    ) -> None:
        self.message = message
        self.path = None if path is None else Path(path)
        self.line = line
        self.field = field
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = ""
        if self.path is not None:
            where = str(self.path)
            if self.line is not None:
                where += f":{self.line}"
            where += ": "
        field = f"field '{self.field}': " if self.field else ""
        return f"{where}{field}{self.message}"


class LayoutError(SkincalError):
    """A skinGui ``.ini`` layout file is malformed."""


class PositionsError(SkincalError):
    """A taxel positions file is malformed."""


class RobotModelError(SkincalError):
    """A URDF, robot name, link or skin frame cannot be found or used."""


class ModelError(SkincalError):
    """A skin model cannot be built from the given sources."""


class CaptureError(SkincalError):
    """An RGB-D capture is missing, malformed or unusable."""


class RegistrationError(SkincalError):
    """A registration or fit failed in a way the caller must handle."""
