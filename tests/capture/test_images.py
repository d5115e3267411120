"""PNG files are checked chunk by chunk before OpenCV decodes them."""

import struct
import zlib

import cv2
import numpy as np
import pytest

from skincal.capture.images import png_size, read_image
from skincal.errors import CaptureError


def png_bytes(width=16, height=12) -> bytes:
    return cv2.imencode(".png", np.full((height, width), 300, np.uint16))[1].tobytes()


def with_header(data: bytes, width: int, height: int) -> bytes:
    """``data`` with its IHDR claiming ``width`` x ``height``, CRC made right again."""
    b = bytearray(data)
    b[16:24] = struct.pack(">II", width, height)
    b[29:33] = struct.pack(">I", zlib.crc32(bytes(b[12:29])))
    return bytes(b)


def test_a_good_png_gives_its_size_and_pixels(tmp_path):
    path = tmp_path / "d.png"
    path.write_bytes(png_bytes(16, 12))
    assert png_size(path) == (16, 12)
    image = read_image(path, cv2.IMREAD_UNCHANGED)
    assert image.shape == (12, 16) and image.dtype == np.uint16 and (image == 300).all()


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda d: d[:20] + b"X" + d[21:], "fails its CRC"),
        (lambda d: d[:-20], "truncated|runs past the end"),
        (lambda d: d[:-12], "no image data or no IEND"),
        (lambda d: b"GIF89a" + d[6:], "not a PNG"),
        (lambda d: d[:40] + bytes([d[40] ^ 0xFF]) + d[41:], "fails its CRC"),
        (lambda d: with_header(d, 40_000, 40_000), "40000x40000 image is not a camera frame"),
    ],
)
def test_a_damaged_png_is_refused_before_decoding(tmp_path, damage, message):
    path = tmp_path / "d.png"
    path.write_bytes(damage(png_bytes()))
    with pytest.raises(CaptureError, match=message):
        read_image(path, cv2.IMREAD_UNCHANGED)
