"""One way in for every capture the commands read: a capture folder or a RealSense recording."""

from __future__ import annotations

from pathlib import Path

from skincal.capture.types import Capture


def open_capture(path: str | Path) -> Capture:
    """A capture folder (design.md) or a RealSense recording (``.bag``, ``.db3``), on the
    pinhole camera of its matrix (a recording's raw frames undistorted,
    ``capture.distortion``). Bad input: a ``CaptureError`` naming the file and field."""
    from skincal.capture.distortion import undistorted
    from skincal.capture.folder import read_capture
    from skincal.capture.realsense import RECORDING_SUFFIXES, read_recording

    path = Path(path)
    if path.suffix.lower() in RECORDING_SUFFIXES:
        return undistorted(read_recording(path))
    return read_capture(path)
