"""The capture job: snapshots from a RealSense camera, or frames of a recording, written as a
capture folder (design.md)."""

from __future__ import annotations

from pathlib import Path

from skincal.capture.folder import write_capture
from skincal.capture.realsense import DepthFilters, read_recording, record_live
from skincal.errors import CaptureError

__all__ = ["DepthFilters", "capture_job"]


def capture_job(
    out: Path,
    realsense: bool = False,
    bag: Path | None = None,
    serial: str | None = None,
    resolution: tuple[int, int] = (1280, 720),
    shots: int = 3,
    interval_s: float = 2.0,
    preview: bool = True,
    filters: DepthFilters = DepthFilters(),
    every: int = 1,
    sharpest: bool = False,
    max_frames: int | None = None,
):
    """Record from a live camera (``realsense``) or convert a recording (``bag``); returns the
    capture written to ``out``."""
    if realsense == (bag is not None):
        raise CaptureError("give either --realsense or --bag FILE", field="--realsense")
    if bag is not None:
        capture = read_recording(bag, every, sharpest, max_frames, filters)
    else:
        capture = record_live(serial, resolution, 30, shots, interval_s, preview, filters)
    write_capture(capture, out)
    return capture
