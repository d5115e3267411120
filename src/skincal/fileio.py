"""Atomic file writes: a temporary file in the target folder, then a rename.

So a failed or interrupted job never leaves a half-written output, and readers of the target
see either the old file or the new one.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from skincal.errors import SkincalError


def atomic_write_text(path: str | Path, text: str, *, protect: tuple[Path, ...] = ()) -> Path:
    """Write ``text`` to ``path`` atomically; refuse to overwrite any path in ``protect``."""
    return atomic_write_bytes(path, text.encode("utf-8"), protect=protect)


def atomic_write_bytes(path: str | Path, data: bytes, *, protect: tuple[Path, ...] = ()) -> Path:
    """Write ``data`` to ``path`` atomically; refuse to overwrite any path in ``protect``."""
    path = Path(path)
    for guarded in protect:
        if (
            guarded is not None
            and path.exists()
            and Path(guarded).exists()
            and path.resolve() == Path(guarded).resolve()
        ):
            raise SkincalError("refusing to overwrite an input file", path=path, field="--out")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        # mkstemp creates 0600; outputs are ordinary files, readable as the umask allows
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_points_csv(path: str | Path, id_column: str) -> dict[int, tuple[float, float, float]]:
    """Id -> (x, y, z) metres from a CSV with header ``<id_column>,x,y,z`` (e.g. markers or
    taxels probed with a motion-capture system); raises ``SkincalError`` naming file and line
    for a bad header, a bad or non-finite number, an id listed twice or a coordinate that is
    not metres."""
    from skincal.validate import csv_rows, parse_number, read_text

    path = Path(path)
    points: dict[int, tuple[float, float, float]] = {}
    for line, row in csv_rows(read_text(path), path, (id_column, "x", "y", "z")):
        key = parse_number(row[id_column], path=path, field=id_column, line=line, integer=True)
        xyz = tuple(parse_number(row[k], path=path, field=k, line=line) for k in ("x", "y", "z"))
        if key in points:
            raise SkincalError(f"{id_column} {key} is listed twice", path=path, line=line)
        if max(abs(v) for v in xyz) > 5.0:
            raise SkincalError(
                "a coordinate above 5 m: the file must be in metres", path=path, line=line
            )
        points[key] = xyz
    return points
