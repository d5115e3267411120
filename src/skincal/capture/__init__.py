"""RGB-D captures: ``Capture`` / ``Frame`` types and the capture folder format (design.md)."""

from skincal.capture.folder import read_capture, write_capture
from skincal.capture.source import open_capture
from skincal.capture.types import CameraIntrinsics, Capture, Frame

__all__ = ["CameraIntrinsics", "Capture", "Frame", "open_capture", "read_capture", "write_capture"]
