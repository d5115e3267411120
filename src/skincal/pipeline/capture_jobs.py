"""The capture job: snapshots from a RealSense camera, or frames of a recording, written as a
capture folder (design.md)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from skincal.capture.folder import write_capture
from skincal.capture.realsense import DepthFilters, read_recording, record_live
from skincal.errors import CaptureError

__all__ = ["DepthFilters", "LiveSettings", "RecordingSelection", "capture_job"]


@dataclass(frozen=True)
class LiveSettings:
    """How a live camera is recorded: the one of ``serial`` (None: the first found) at
    ``resolution`` (width, height) pixels; in a ``preview`` window by hand, else ``shots``
    snapshots ``interval_s`` seconds apart."""

    serial: str | None = None
    resolution: tuple[int, int] = (1280, 720)
    shots: int = 3
    interval_s: float = 2.0
    preview: bool = True


@dataclass(frozen=True)
class RecordingSelection:
    """Which frames of a recording are kept: every ``every``-th, or with ``sharpest`` the
    sharpest of each second; at most ``max_frames`` (None: all)."""

    every: int = 1
    sharpest: bool = False
    max_frames: int | None = None


def capture_job(
    out: Path,
    realsense: bool = False,
    bag: Path | None = None,
    live: LiveSettings = LiveSettings(),
    filters: DepthFilters = DepthFilters(),
    selection: RecordingSelection = RecordingSelection(),
):
    """Record from a live camera (``realsense``) or convert a recording (``bag``); returns the
    capture written to ``out``."""
    if realsense == (bag is not None):
        raise CaptureError("give either --realsense or --bag FILE", field="--realsense")
    if bag is not None:
        capture = read_recording(
            bag, selection.every, selection.sharpest, selection.max_frames, filters
        )
    else:
        capture = record_live(
            live.serial, live.resolution, 30, live.shots, live.interval_s, live.preview, filters
        )
    write_capture(capture, out)
    return capture
