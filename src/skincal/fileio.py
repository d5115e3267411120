"""Atomic file writes, alone or published together, and the cleanup after an interrupted run.

A write goes to a temporary file in the target folder (``.NAME.PID-TOKEN.tmp``), is flushed to
disk, then renamed over the target, so a reader sees the old file or the new one. Inside
``published_together()`` the renames wait for the end of the block: a journal listing every
pending rename is written first (itself atomically), then the renames are done and the journal
removed. After a kill, ``recover`` (run before the next write into the folder) finishes a
journal's renames (all the new outputs) or, with no journal, removes the temporary files (all
the old outputs stay); temporary files of a process still running are left alone.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import json
import os
import re
import secrets
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from skincal.errors import SkincalError

JOURNAL_PREFIX = ".skincal-publish."
_TEMPORARY = re.compile(r"^\.(?P<name>.*)\.(?P<pid>\d+)-[0-9a-f]{8}\.(?P<kind>tmp|journal|old)$")


@dataclass
class _Publication:
    """The active ``published_together`` block: renames waiting for its end, and the folders
    its writes created (removed again, when empty, if the block fails)."""

    renames: list[tuple[Path, Path]] = field(default_factory=list)
    created: list[Path] = field(default_factory=list)

    def abandon(self) -> None:
        for tmp, _ in self.renames:
            tmp.unlink(missing_ok=True)
        for folder in sorted(self.created, key=lambda p: len(p.parts), reverse=True):
            with contextlib.suppress(OSError):  # not empty: something else lives there
                folder.rmdir()


_STAGED: contextvars.ContextVar[_Publication | None] = contextvars.ContextVar(
    "skincal_staged", default=None
)
_RECOVERED: set[Path] = set()


def _token() -> str:
    return f"{os.getpid()}-{secrets.token_hex(4)}"


def _fsync_folder(folder: Path) -> None:
    # POSIX makes a rename durable only once its folder is synced; Windows cannot open folders
    if os.name != "posix":
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    return True


def temporary_path(path: str | Path) -> Path:
    """``.NAME.PID-TOKEN.tmp`` beside ``path``: where a writer puts what it renames to ``path``
    (``recover`` removes it if the writer dies)."""
    path = Path(path)
    publication = _STAGED.get()
    missing = [p for p in (path.parent, *path.parent.parents) if not p.exists()]
    path.parent.mkdir(parents=True, exist_ok=True)
    if publication is not None:
        publication.created.extend(missing)
    _recover_once(path.parent)
    return path.parent / f".{path.name}.{_token()}.tmp"


def _write_durably(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # umask applies
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
    except BaseException:
        path.unlink(missing_ok=True)
        raise


def recover(folder: str | Path) -> None:
    """Finish or undo what an interrupted skincal run left in ``folder``: a journal's pending
    renames are done (the new outputs, complete), then temporary files are removed (the old
    outputs stay). Files of processes still running are not touched."""
    folder = Path(folder)
    if not folder.is_dir():
        return
    entries = sorted(folder.iterdir())
    for journal in (p for p in entries if p.name.startswith(JOURNAL_PREFIX)):
        match = _TEMPORARY.match(journal.name)
        if match is None or not journal.name.endswith(".journal"):
            continue
        if _alive(int(match["pid"])):
            continue
        try:
            renames = json.loads(journal.read_text())["renames"]
        except (ValueError, KeyError, TypeError):
            continue  # not one of ours (a journal is written whole, then renamed)
        for tmp, target in renames:
            if Path(tmp).exists():
                os.replace(tmp, target)
                _fsync_folder(Path(target).parent)
        journal.unlink()
    for path in entries:
        match = _TEMPORARY.match(path.name)
        if match is None or not path.exists() or _alive(int(match["pid"])):
            continue
        if match["kind"] == "old" and not (folder / match["name"]).exists():
            path.rename(folder / match["name"])  # killed mid-swap: the old folder comes back
        elif path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    _fsync_folder(folder)


def _recover_once(folder: Path) -> None:
    folder = folder.resolve()
    if folder not in _RECOVERED:
        recover(folder)
        _RECOVERED.add(folder)


@contextlib.contextmanager
def published_together(journal_folder: str | Path):
    """Every ``atomic_write_*`` inside the block is published at its end, all or none: on an
    exception none of them is, and a kill leaves either all the old files or, once ``recover``
    has run in ``journal_folder``, all the new ones. Nested blocks join the outer one."""
    if _STAGED.get() is not None:
        yield
        return
    publication = _Publication()
    reset = _STAGED.set(publication)
    try:
        yield
    except BaseException:
        publication.abandon()
        raise
    finally:
        _STAGED.reset(reset)
    staged = publication.renames
    if not staged:
        return
    folder = Path(journal_folder)
    folder.mkdir(parents=True, exist_ok=True)
    _recover_once(folder)
    token = _token()
    journal = folder / f"{JOURNAL_PREFIX}{token}.journal"
    pending = folder / f"{JOURNAL_PREFIX}{token}.tmp"
    renames = [[str(tmp.resolve()), str(target.resolve())] for tmp, target in staged]
    try:
        _write_durably(pending, json.dumps({"renames": renames}).encode())
        os.replace(pending, journal)
        _fsync_folder(folder)
    except BaseException:
        pending.unlink(missing_ok=True)
        publication.abandon()
        raise
    for tmp, target in staged:
        os.replace(tmp, target)
    for parent in {target.parent for _, target in staged}:
        _fsync_folder(parent)
    journal.unlink()
    _fsync_folder(folder)


@contextlib.contextmanager
def staged_folder(out: str | Path):
    """A temporary folder beside ``out`` to fill; at the end of the block it replaces ``out``
    (an existing ``out`` is moved aside, the new one renamed in, the old one removed), so a
    reader finds the old folder or the complete new one. On an exception the temporary
    folder is removed and ``out`` stays as it was."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    _recover_once(out.parent)
    token = _token()
    tmp = out.parent / f".{out.name}.{token}.tmp"
    tmp.mkdir()
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        tmp.chmod(0o777 & ~umask)  # a folder like any other, not mkdir's private one
        if out.exists():
            old = out.parent / f".{out.name}.{token}.old"
            out.rename(old)
            tmp.rename(out)
            shutil.rmtree(old)
        else:
            tmp.rename(out)
        _fsync_folder(out.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def into_staged_folder(function):
    """``function(out, ...)`` made to fill a ``staged_folder`` that replaces ``out`` once it
    returns (on an exception ``out`` stays as it was)."""

    @functools.wraps(function)
    def wrapper(out, *args, **kwargs):
        with staged_folder(out) as folder:
            return function(folder, *args, **kwargs)

    return wrapper


def atomic_write_text(path: str | Path, text: str, *, protect: tuple[Path, ...] = ()) -> Path:
    """Write ``text`` to ``path`` atomically; refuse to overwrite any path in ``protect``."""
    return atomic_write_bytes(path, text.encode("utf-8"), protect=protect)


def atomic_write_bytes(path: str | Path, data: bytes, *, protect: tuple[Path, ...] = ()) -> Path:
    """Write ``data`` to ``path`` atomically (published at the end of an enclosing
    ``published_together`` block); refuse to overwrite any path in ``protect``."""
    path = Path(path)
    for guarded in protect:
        if (
            guarded is not None
            and path.exists()
            and Path(guarded).exists()
            and path.resolve() == Path(guarded).resolve()
        ):
            raise SkincalError("refusing to overwrite an input file", path=path, field="--out")
    tmp = temporary_path(path)
    _write_durably(tmp, data)
    publication = _STAGED.get()
    if publication is not None:
        staged = publication.renames
        for index, (earlier, target) in enumerate(staged):
            if target == path:  # written twice in one block: the last write wins
                earlier.unlink(missing_ok=True)
                del staged[index]
                break
        staged.append((tmp, path))
        return path
    try:
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_folder(path.parent)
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
