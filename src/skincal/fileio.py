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
