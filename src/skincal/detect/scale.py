"""The scale the networks read: images resampled so that the pad pitch is the one they learnt.

The shipped networks learnt from the twin's 1280x720 frames (a RealSense, fx about 930, the
camera 0.3-0.5 m from the part's axis), where the pad pitch is 9-20 px. A 16 px window sees
a pad and its
neighbours at that scale only: a phone photo with a 40 px pitch, or a camera at 1 m, shows
the networks pads they never saw. So a frame whose pitch is known (from depth and the focal
length, or the user's pad size) and lies outside that span is resampled to
``NETWORK_PITCH_PX`` before the networks see it, and the detections are mapped back.
Pixel coordinates follow OpenCV (pixel centres at integers) on both sides.
"""

from __future__ import annotations

import numpy as np

# The pad pitch in pixels the networks are run at when a frame is resampled (the middle of
# the span they learnt)
NETWORK_PITCH_PX = 15.0
# The pitches of the frames the networks learnt from: a frame inside is read as it is. The
# pitch from the depth (``TaxelDetector.skin_pitch_px``) of 20 training frames spans 8.7-18.2
# px, and of the 16 frames of benchmarks/detector.py 10.4-18.2 (with a lower edge of 11 px
# the two at 10.4-10.7 were upsampled, and the dense pass alone lost 4.5 points of recall
# over the 16); the upper edge leaves a margin
TRAINED_PITCH_PX = (8.5, 24.0)


def network_scale(pitch_px: float | None) -> float:
    """The factor to resize a frame whose pad pitch is ``pitch_px`` pixels by, so that the
    networks read it at a pitch they learnt: 1 inside ``TRAINED_PITCH_PX`` or where the pitch
    is unknown (None, not finite, not positive), else ``NETWORK_PITCH_PX / pitch_px``."""
    if pitch_px is None or not np.isfinite(pitch_px) or pitch_px <= 0:
        return 1.0
    low, high = TRAINED_PITCH_PX
    return 1.0 if low <= pitch_px <= high else NETWORK_PITCH_PX / float(pitch_px)


def resampled(color: np.ndarray, scale: float) -> np.ndarray:
    """``color`` (H, W, C) resized by ``scale`` (area averaging when shrinking)."""
    import cv2

    if abs(scale - 1.0) < 1e-3:
        return color
    interpolation = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    return cv2.resize(color, None, fx=scale, fy=scale, interpolation=interpolation)


def resampled_depth(depth: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``depth`` (H, W) resized to ``shape`` (h, w) by the nearest pixel: averaging would mix
    the skin's depth with the background's (and with 0, no depth) at every edge."""
    import cv2

    if depth.shape[:2] == tuple(shape):
        return depth
    return cv2.resize(depth, (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)


def to_resampled(uv: np.ndarray, scale: float) -> np.ndarray:
    """Pixel coordinates (N, 2) in an image resized by ``scale`` (OpenCV's pixel centres)."""
    return (uv + 0.5) * scale - 0.5


def from_resampled(uv: np.ndarray, scale: float) -> np.ndarray:
    """Pixel coordinates (N, 2) back from an image resized by ``scale``."""
    return (uv + 0.5) / scale - 0.5
