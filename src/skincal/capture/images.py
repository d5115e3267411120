"""Image files read safely: a PNG's chunk structure is checked before it is decoded.

OpenCV decodes what it is given; a PNG with a damaged chunk can take seconds to be refused, and
one whose header claims more than 2^30 pixels makes it raise. Every PNG chunk carries a CRC32,
so a damaged file is found in a millisecond by walking its chunks first, and its size is read
from its header without decoding.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from skincal.errors import CaptureError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAX_PIXELS = 100_000_000  # 10^8: far above any camera, far below what exhausts memory


def png_size(path: str | Path, error: type[CaptureError] = CaptureError) -> tuple[int, int]:
    """``(width, height)`` of a PNG whose chunks are all whole and pass their CRC, which
    starts with IHDR, holds image data and ends with IEND; raises ``error`` naming the file and
    the first bad chunk otherwise."""
    path = Path(path)
    data = path.read_bytes()
    if not data.startswith(PNG_SIGNATURE):
        raise error("not a PNG file", path=path)
    at, types, size = len(PNG_SIGNATURE), [], None
    while at < len(data):
        if at + 12 > len(data):
            raise error("the file ends inside a chunk (truncated)", path=path)
        (length,) = struct.unpack(">I", data[at : at + 4])
        kind = data[at + 4 : at + 8]
        end = at + 12 + length
        if end > len(data):
            raise error(f"chunk {kind!r} runs past the end of the file", path=path)
        (crc,) = struct.unpack(">I", data[end - 4 : end])
        if zlib.crc32(data[at + 4 : end - 4]) != crc:
            raise error(f"chunk {kind!r} fails its CRC (the file is damaged)", path=path)
        if not types and (kind != b"IHDR" or length != 13):
            raise error("the first chunk is not a 13-byte IHDR", path=path)
        if kind == b"IHDR":
            size = struct.unpack(">II", data[at + 8 : at + 16])
        types.append(kind)
        at = end
        if kind == b"IEND":
            break
    if not types or types[-1] != b"IEND" or b"IDAT" not in types:
        raise error("no image data or no IEND chunk (truncated)", path=path)
    width, height = size
    if not 0 < width * height <= MAX_PIXELS:
        raise error(f"a {width}x{height} image is not a camera frame", path=path)
    return int(width), int(height)


def read_image(path: str | Path, flags: int | None = None) -> np.ndarray:
    """The image at ``path`` as OpenCV reads it (``flags``: ``cv2.IMREAD_*``, default colour,
    BGR); a PNG is checked by ``png_size`` first. Raises ``CaptureError`` naming the file."""
    import cv2

    path = Path(path)
    try:  # is_file itself raises for a name the file system refuses (too long, ...)
        if not path.is_file():
            raise CaptureError("image not found", path=path)
        if path.suffix.lower() == ".png":
            png_size(path)
    except OSError as exc:
        raise CaptureError(f"cannot read image: {exc.strerror}", path=path) from None
    try:
        image = cv2.imread(str(path), cv2.IMREAD_COLOR if flags is None else flags)
    except cv2.error as exc:  # e.g. a JPEG header claiming more than 2^30 pixels
        raise CaptureError(f"cannot read image ({exc.err})", path=path) from None
    if image is None:
        raise CaptureError("cannot read image", path=path)
    return image
