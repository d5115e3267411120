"""skinManager's configuration (``skinManAll.ini`` and its kin): which positions file each skin
part reads. A yarp ``.ini`` list is ``key ( a b c )`` and continues over lines that end in a
backslash; a line inside a list without one ends the list there for yarp, so the parts listed
after it are silently not read (a finding)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from skincal.errors import ModelError
from skincal.model.findings import Finding, Severity
from skincal.validate import read_text

_COMMENT = re.compile(r"(^|\s)(%|//|#).*$")


@dataclass(frozen=True)
class SkinManagerConfig:
    """``positions_files``: the ``taxelPositionFiles`` entries as written (relative to the
    configuration's folder), in skin-part order; ``findings``: problems of the list itself."""

    path: Path
    positions_files: tuple[str, ...]
    findings: tuple[Finding, ...]


def read_skin_manager(path: str | Path) -> SkinManagerConfig:
    """The positions files a skinManager configuration lists; raises ``ModelError`` naming the
    file and line when it has no ``taxelPositionFiles ( ... )`` list."""
    path = Path(path)
    lines = read_text(path, error=ModelError).splitlines()
    start = next(
        (i for i, line in enumerate(lines) if line.split()[:1] == ["taxelPositionFiles"]), None
    )
    if start is None:
        raise ModelError("no taxelPositionFiles list", path=path, field="taxelPositionFiles")
    entries: list[str] = []
    findings: list[Finding] = []
    body = lines[start].split("taxelPositionFiles", 1)[1]
    if "(" not in body:
        raise ModelError(
            "taxelPositionFiles must be a list: ( a b ... )",
            path=path,
            line=start + 1,
            field="taxelPositionFiles",
        )
    body = body.split("(", 1)[1]
    number = start
    while True:
        text = _COMMENT.sub("", body)
        closed = ")" in text
        text = text.split(")", 1)[0]
        continued = text.rstrip().endswith("\\")
        entries += [t for t in text.replace("\\", " ").split() if t]
        if closed:
            break
        if not continued:
            findings.append(
                Finding(
                    Severity.WARNING,
                    "list-continuation",
                    f"line {number + 1} of taxelPositionFiles does not end in a backslash: "
                    "yarp ends the list there, so the files after it are not read",
                    (),
                    str(path),
                )
            )
        number += 1
        if number >= len(lines):
            raise ModelError(
                "taxelPositionFiles is not closed with ')'",
                path=path,
                line=start + 1,
                field="taxelPositionFiles",
            )
        body = lines[number]
    return SkinManagerConfig(path, tuple(entries), tuple(findings))
