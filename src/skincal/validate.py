"""One validation layer for every file skincal reads: text, JSON and CSV read with guards on
size, encoding and nesting, then values checked for type, finiteness, range and shape.

Every check raises the caller's ``SkincalError`` subclass naming the file, the line or key, and
the field, so a reader needs no ``try/except`` of its own around parsing. Checks of arrays in
memory (``check_rgb``) name the argument, as scikit-image's do.
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Iterator
from numbers import Real
from pathlib import Path

import numpy as np

from skincal.errors import SkincalError

MAX_TEXT_BYTES = 64 * 2**20  # the largest reference file skincal reads is ~100 kB
MAX_JSON_DEPTH = 32  # capture files nest 4 deep; the guard keeps json's recursion bounded
MAX_CSV_FIELD = 4096  # a CSV field is one number or word
# ids and indices: the file formats store them as 32-bit integers (iCub's skin_manager)
INT_LIMIT = 2**31 - 1

_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_BRACKET = re.compile(r"[\[\]{}]")


def read_text(
    path: str | Path, *, error: type[SkincalError] = SkincalError, max_bytes: int = MAX_TEXT_BYTES
) -> str:
    """The UTF-8 text of ``path`` (a UTF-8 byte-order mark is dropped; CRLF is left to the line
    splitting). Raises ``error`` for a missing or unreadable file, one above ``max_bytes``,
    UTF-16 text, or bytes that are not UTF-8, naming the line of the first bad byte."""
    path = Path(path)
    try:  # is_file itself raises for a name the file system refuses (too long, ...)
        if not path.is_file():
            raise error("file not found", path=path)
        size = path.stat().st_size
        if size > max_bytes:
            raise error(f"{size} bytes; a file of this kind is at most {max_bytes}", path=path)
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"cannot read the file: {exc.strerror}", path=path) from None
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise error("UTF-16 text: save the file as UTF-8", path=path, field="encoding")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise error(
            f"byte 0x{data[exc.start]:02x} is not UTF-8 text",
            path=path,
            line=line,
            field="encoding",
        ) from None


def _line_of(text: str, index: int) -> int:
    return text.count("\n", 0, index) + 1


def load_json(
    path: str | Path,
    *,
    error: type[SkincalError] = SkincalError,
    max_bytes: int = MAX_TEXT_BYTES,
    max_depth: int = MAX_JSON_DEPTH,
):
    """The JSON document of ``path``: ``read_text``'s guards and nesting at most ``max_depth``
    deep. ``NaN`` and ``Infinity`` (not JSON, though Python writes them) are read as floats,
    so that ``check_number`` refuses them naming their field."""
    text = read_text(path, error=error, max_bytes=max_bytes)
    depth = 0
    for match in _BRACKET.finditer(_STRING.sub('""', text)):
        depth += 1 if match.group() in "[{" else -1
        if depth > max_depth:
            raise error(f"nested more than {max_depth} deep", path=path, field="nesting")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"not valid JSON ({exc.msg})", path=path, line=exc.lineno) from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise error(f"not valid JSON ({exc})", path=path, field="number") from None


def csv_rows(
    text: str,
    path: str | Path,
    required: tuple[str, ...],
    *,
    error: type[SkincalError] = SkincalError,
    max_field: int = MAX_CSV_FIELD,
) -> Iterator[tuple[int, dict[str, str]]]:
    """``(line, row)`` of a CSV text whose header names every column of ``required``; keys
    and values stripped, missing values ``''``. Raises ``error`` for a missing column, a field
    above ``max_field`` characters, or a line the csv module cannot split."""
    lines = text.splitlines()
    for number, line in enumerate(lines, start=1):
        if len(line) > max_field:
            raise error(
                f"a line of {len(line)} characters; a field is at most {max_field}",
                path=path,
                line=number,
            )
    reader = csv.reader(lines)
    try:
        header = [h.strip() for h in next(reader, [])]
        missing = [name for name in required if name not in header]
        if missing:
            raise error(
                f"expected a header {','.join(required)}; it is '{','.join(header)}'",
                path=path,
                line=1,
                field=missing[0],
            )
        for values in reader:
            if not any(v.strip() for v in values):
                continue
            row = {name: "" for name in header}
            row.update({h: v.strip() for h, v in zip(header, values, strict=False)})
            yield reader.line_num, row
    except csv.Error as exc:
        raise error(f"not a CSV line ({exc})", path=path, line=reader.line_num + 1) from None


def parse_number(
    text: str,
    *,
    path: str | Path | None,
    field: str,
    line: int | None = None,
    error: type[SkincalError] = SkincalError,
    **checks,
) -> float | int:
    """A number from its text, checked by ``check_number`` (``checks``: its ``integer``,
    ``minimum``, ``maximum``)."""
    try:
        value = int(text) if checks.get("integer") else float(text)
    except ValueError:
        try:
            value = float(text)  # an integer written 1e3 or 3.0: checked whole below
        except ValueError:
            raise error(
                f"expected a number, got '{text[:40]}'", path=path, line=line, field=field
            ) from None
    return check_number(value, path=path, field=field, line=line, error=error, **checks)


def check_number(
    value,
    *,
    path: str | Path | None,
    field: str,
    line: int | None = None,
    error: type[SkincalError] = SkincalError,
    integer: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
) -> float | int:
    """``value`` as a finite float (or an int with ``integer``: whole and within 32 bits),
    within ``[minimum, maximum]``; ``bool`` and text are not numbers."""
    if isinstance(value, bool) or not isinstance(value, Real):
        shown = json.dumps(value)[:40] if isinstance(value, str | list | dict) else repr(value)
        raise error(f"expected a number, got {shown}", path=path, line=line, field=field)
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise error(f"expected a finite number, got {value}", path=path, line=line, field=field)
    if integer:
        if number != int(number) or abs(int(value)) > INT_LIMIT:
            raise error(
                f"expected an integer within 32 bits, got {value}",
                path=path,
                line=line,
                field=field,
            )
        number = int(value)
    if minimum is not None and number < minimum:
        raise error(f"must be >= {minimum:g}, got {value}", path=path, line=line, field=field)
    if maximum is not None and number > maximum:
        raise error(f"must be <= {maximum:g}, got {value}", path=path, line=line, field=field)
    return number


def check_array(
    value,
    shape: tuple[int, ...],
    *,
    path: str | Path | None,
    field: str,
    line: int | None = None,
    error: type[SkincalError] = SkincalError,
) -> np.ndarray:
    """Nested lists of finite numbers of exactly ``shape`` as a float64 array."""

    def flat(node, dims, out):
        if not dims:
            out.append(check_number(node, path=path, field=field, line=line, error=error))
            return
        if not isinstance(node, list | tuple) or len(node) != dims[0]:
            got = (
                f"{len(node)} entries" if isinstance(node, list | tuple) else json.dumps(node)[:40]
            )
            raise error(
                f"expected {' x '.join(map(str, shape))} numbers; found {got} where "
                f"{dims[0]} were due",
                path=path,
                line=line,
                field=field,
            )
        for item in node:
            flat(item, dims[1:], out)

    values: list[float] = []
    flat(value, shape, values)
    return np.array(values, dtype=float).reshape(shape)


def check_rigid(
    T,
    *,
    path: str | Path | None,
    field: str,
    error: type[SkincalError] = SkincalError,
    tolerance: float = 1e-3,
) -> np.ndarray:
    """A rigid transform (4, 4): finite, a rotation (orthonormal, det +1 within
    ``tolerance``), last row 0 0 0 1, translation under 100 m."""
    T = check_array(T, (4, 4), path=path, field=field, error=error)
    R = T[:3, :3]
    if (
        np.abs(R).max() > 1.0 + tolerance
        or np.abs(R @ R.T - np.eye(3)).max() > tolerance
        or abs(np.linalg.det(R) - 1.0) > tolerance
        or np.abs(T[3] - (0, 0, 0, 1)).max() > tolerance
    ):
        raise error(
            "not a rigid transform (a rotation, a translation and a last row 0 0 0 1)",
            path=path,
            field=field,
        )
    if np.abs(T[:3, 3]).max() > 100.0:
        raise error("a translation above 100 m: poses are in metres", path=path, field=field)
    return T


def check_object(value, *, path: str | Path, field: str, error: type[SkincalError] = SkincalError):
    """``value`` must be a JSON object (dict)."""
    if not isinstance(value, dict):
        raise error(f"expected an object, got {json.dumps(value)[:40]}", path=path, field=field)
    return value


def require(mapping: dict, key: str, *, path: str | Path, error: type[SkincalError] = SkincalError):
    """``mapping[key]``, or ``error`` naming the missing key."""
    if key not in mapping:
        raise error(f"missing key '{key}'", path=path, field=key)
    return mapping[key]


def check_rgb(image, name: str = "color", error: type[Exception] = ValueError) -> np.ndarray:
    """``image`` must be ``(H, W, 3) uint8`` RGB; raises ``error`` naming ``name``."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise error(f"{name} must be (H, W, 3) uint8 RGB, got {image.shape} {image.dtype}")
    return image
