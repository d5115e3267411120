"""Taxel positions files, as skinManager / skinDynLib read them.

Format::

    name            <link frame>
    spatial_sampling taxel
    taxel2Repr      ( r0 r1 ... )          one entry per row: -1 unused, -2 thermal pad,
                                           else the id of the module's centre taxel
    [calibration]
    x y z nx ny nz                         one row per taxel id (metres); all-zero = no taxel

Extra header keys are kept in order. Values round-trip exactly: the writer prints each number
with 6 decimals when that is exact, else with the shortest text that reads back the same.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skincal.errors import PositionsError
from skincal.fileio import atomic_write_text

UNUSED = -1
THERMAL = -2
MAX_COORDINATE_M = 5.0  # skin sits within a link; a larger coordinate is a file in mm
MAX_NORMAL = 10.0  # normals are unit vectors; lint reports those that are not, up to this


@dataclass(frozen=True)
class PositionsFile:
    """A positions file: ``positions`` (N, 3) metres and ``normals`` (N, 3) per taxel row.

    ``taxel2repr`` (K,) int (K usually N; the linter reports when not); ``header`` keeps the
    other ``key value`` lines in order; ``row_lines`` (N,) the 1-based line of each row.
    """

    name: str
    spatial_sampling: str
    taxel2repr: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    header: tuple[tuple[str, str], ...] = ()
    path: Path | None = None
    row_lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def n_rows(self) -> int:
        return len(self.positions)

    @property
    def used_rows(self) -> np.ndarray:
        """(N,) bool: rows that hold a taxel (not all six values zero)."""
        return np.any(np.c_[self.positions, self.normals] != 0.0, axis=1)

    @property
    def module_ids(self) -> np.ndarray:
        """Sorted module ids (row // 12) with at least one used row."""
        return np.unique(np.flatnonzero(self.used_rows) // 12)


def _strip_comment(line: str) -> str:
    for marker in ("//", "#"):
        index = line.find(marker)
        if index >= 0:
            line = line[:index]
    return line


@dataclass
class _Scanned:
    """What one pass over a positions file's lines found, before any whole-file check."""

    name: str | None = None
    sampling: str | None = None
    repr_tokens: list[str] | None = None
    repr_line: int | None = None
    header: list[tuple[str, str]] = field(default_factory=list)
    rows: list[list[float]] = field(default_factory=list)
    row_lines: list[int] = field(default_factory=list)
    in_calibration: bool = False


def _check_section(text: str, path: Path, number: int) -> None:
    """A ``[section]`` line: only ``[calibration]`` is allowed."""
    section = text.strip("[] \t")
    if section != "calibration":
        raise PositionsError(
            f"unexpected section [{section}], expected [calibration]",
            path=path,
            line=number,
            field="section",
        )


def _parse_calibration_row(text: str, path: Path, number: int) -> list[float]:
    """One ``x y z nx ny nz`` row (metres, unit normal) of the ``[calibration]`` section."""
    from skincal.validate import parse_number

    tokens = text.split()
    if len(tokens) != 6:
        raise PositionsError(
            f"calibration row has {len(tokens)} values, expected 6 (x y z nx ny nz)",
            path=path,
            line=number,
            field="row",
        )
    values = [
        parse_number(t, path=path, field=column, line=number, error=PositionsError)
        for t, column in zip(tokens, ("x", "y", "z", "nx", "ny", "nz"), strict=True)
    ]
    if max(abs(v) for v in values[3:]) > MAX_NORMAL:
        raise PositionsError(
            f"a normal component above {MAX_NORMAL:g}: normals are unit vectors",
            path=path,
            line=number,
            field="row",
        )
    if max(abs(v) for v in values[:3]) > MAX_COORDINATE_M:
        raise PositionsError(
            f"a coordinate above {MAX_COORDINATE_M:g} m: positions are in metres",
            path=path,
            line=number,
            field="row",
        )
    return values


def _read_taxel2repr_tokens(
    lines: list[str], index: int, rest: str, path: Path, number: int
) -> tuple[list[str], int]:
    """The tokens of a ``taxel2Repr ( ... )`` list starting with ``rest`` on line ``number``;
    returns them and the index of the first line after the list."""
    body = rest
    # The list may span lines until its closing parenthesis.
    while ")" not in body and index < len(lines):
        body += " " + _strip_comment(lines[index])
        index += 1
    if not body.startswith("(") or ")" not in body:
        raise PositionsError(
            "taxel2Repr must be a list in parentheses: ( a b c ... )",
            path=path,
            line=number,
            field="taxel2Repr",
        )
    return body[1 : body.index(")")].split(), index


def _scan_lines(lines: list[str], path: Path) -> _Scanned:
    """One pass over the file's lines: header keys, the taxel2Repr list and calibration rows."""
    scanned = _Scanned()
    index = 0
    while index < len(lines):
        number = index + 1
        text = _strip_comment(lines[index]).strip()
        index += 1
        if not text:
            continue
        if text.startswith("["):
            _check_section(text, path, number)
            scanned.in_calibration = True
            continue
        if scanned.in_calibration:
            scanned.rows.append(_parse_calibration_row(text, path, number))
            scanned.row_lines.append(number)
            continue
        key, rest = (text.split(None, 1) + [""])[:2]
        rest = rest.strip()
        if key == "taxel2Repr":
            scanned.repr_line = number
            scanned.repr_tokens, index = _read_taxel2repr_tokens(lines, index, rest, path, number)
        elif key == "name":
            scanned.name = rest
        elif key == "spatial_sampling":
            scanned.sampling = rest
        else:
            scanned.header.append((key, rest))
    return scanned


def _parse_taxel2repr(tokens: list[str] | None, line: int | None, path: Path) -> np.ndarray:
    """(K,) int taxel2Repr entries; empty when the file has no such list."""
    from skincal.validate import parse_number

    taxel2repr = np.zeros(0, dtype=int)
    if tokens is not None:
        taxel2repr = np.array(
            [
                parse_number(
                    t,
                    path=path,
                    field="taxel2Repr",
                    line=line,
                    error=PositionsError,
                    integer=True,
                )
                for t in tokens
            ],
            dtype=int,
        )
    return taxel2repr


def read_positions(path: str | Path, link: str | None = None) -> PositionsFile:
    """Parse a positions file; raises ``PositionsError`` naming file, line and field, also
    when ``link`` is given and the file's ``name`` (its frame) is another."""
    from skincal.validate import read_text

    path = Path(path)
    lines = read_text(path, error=PositionsError).splitlines()
    scanned = _scan_lines(lines, path)
    name = scanned.name

    if name is None:
        raise PositionsError("missing header key 'name' (the link frame)", path=path, field="name")
    if not scanned.in_calibration:
        raise PositionsError("missing [calibration] section", path=path, field="[calibration]")
    if not scanned.rows:
        raise PositionsError("[calibration] has no rows", path=path, field="[calibration]")
    taxel2repr = _parse_taxel2repr(scanned.repr_tokens, scanned.repr_line, path)
    data = np.array(scanned.rows, dtype=float)
    if link is not None and name != link:
        raise PositionsError(
            f"the file is in frame '{name}', not in link '{link}'", path=path, field="name"
        )
    return PositionsFile(
        name=name,
        spatial_sampling=scanned.sampling or "taxel",
        taxel2repr=taxel2repr,
        positions=data[:, :3].copy(),
        normals=data[:, 3:].copy(),
        header=tuple(scanned.header),
        path=path,
        row_lines=np.array(scanned.row_lines, dtype=int),
    )


def format_value(value: float) -> str:
    """Six decimals when exact (the robot files' style), else the shortest exact text."""
    text = f"{value:.6f}"
    if float(text) == value:
        return text
    return np.format_float_positional(value, unique=True, trim="-")


def positions_text(positions_file: PositionsFile) -> str:
    """The file's text, in the robot's format."""
    pf = positions_file
    lines = [f"name\t{pf.name}", f"spatial_sampling\t{pf.spatial_sampling}"]
    for key, value in pf.header:
        lines.append(f"{key}\t{value}")
    lines.append("taxel2Repr ( " + " ".join(str(int(v)) for v in pf.taxel2repr) + " )")
    lines.append("")
    lines.append("[calibration]")
    for p, n in zip(pf.positions, pf.normals, strict=False):
        lines.append(" ".join(format_value(float(v)) for v in (*p, *n)))
    return "\n".join(lines) + "\n"


def write_positions(
    positions_file: PositionsFile, path: str | Path, *, protect: tuple[Path, ...] = ()
) -> Path:
    """Write atomically; ``protect`` lists input files that must never be overwritten."""
    pf = positions_file
    if pf.positions.shape != pf.normals.shape or pf.positions.ndim != 2:
        raise PositionsError("positions and normals must both be (N, 3)", path=path)
    return atomic_write_text(path, positions_text(pf), protect=protect)
