"""Lens distortion: the camera SDK's model and coefficients, and the undistortion of a capture.

A capture folder may carry ``"distortion": {"model": ..., "coeffs": [...]}`` in
``intrinsic.json`` (RealSense names, as ``rs2_intrinsics`` gives them). Its colour and aligned
depth images are then raw, distorted images; reading the folder resamples both onto the pinhole
camera of the same ``K`` (colour bilinear, depth nearest so no depth is invented across an
edge), so every later stage sees a pinhole camera. Folders without the key are pinhole already.

Models (normalised image coordinates ``x, y``; ``r^2 = x^2 + y^2``):

- ``brown_conrady``: OpenCV's model, undistorted -> distorted, coeffs ``k1 k2 p1 p2 k3``;
- ``inverse_brown_conrady``: the same polynomial, but mapping distorted -> undistorted (the
  RealSense D400 colour camera's model);
- ``kannala_brandt4``: the fisheye model, coeffs ``k1 k2 k3 k4`` (OpenCV's ``cv2.fisheye``);
- ``none``.
"""

from __future__ import annotations

import numpy as np

from skincal.capture.types import CameraIntrinsics, Capture, Frame, LensDistortion

INVERSION_ITERATIONS = 20  # fixed-point steps inverting inverse_brown_conrady (< 1e-6 px)


def _brown_conrady(x: np.ndarray, y: np.ndarray, k: tuple[float, ...]):
    k1, k2, p1, p2, k3 = k[:5]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
    return (
        x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
        y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y,
    )


def distorted_pixels(
    intrinsics: CameraIntrinsics, distortion: LensDistortion
) -> tuple[np.ndarray, np.ndarray]:
    """``(map_u, map_v)`` (H, W) float32: where each pixel of the pinhole image lies in the
    raw, distorted image (``cv2.remap``'s maps)."""
    import cv2

    K = intrinsics.K
    size = (intrinsics.width, intrinsics.height)
    coeffs = np.array(distortion.coeffs, dtype=float)
    if distortion.model == "brown_conrady":
        return cv2.initUndistortRectifyMap(K, coeffs[:5], None, K, size, cv2.CV_32FC1)
    if distortion.model == "kannala_brandt4":
        return cv2.fisheye.initUndistortRectifyMap(K, coeffs[:4], np.eye(3), K, size, cv2.CV_32FC1)
    # inverse_brown_conrady: the polynomial takes distorted to undistorted; invert it
    u, v = np.meshgrid(np.arange(size[0], dtype=float), np.arange(size[1], dtype=float))
    xu, yu = (u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy
    xd, yd = xu.copy(), yu.copy()
    for _ in range(INVERSION_ITERATIONS):
        gx, gy = _brown_conrady(xd, yd, distortion.coeffs)
        xd, yd = xd + (xu - gx), yd + (yu - gy)
    return (
        (xd * intrinsics.fx + intrinsics.cx).astype(np.float32),
        (yd * intrinsics.fy + intrinsics.cy).astype(np.float32),
    )


def undistorted(capture: Capture) -> Capture:
    """``capture`` on the pinhole camera of its ``K``: every frame's colour (bilinear) and
    depth (nearest; 0 where the raw image has no pixel) resampled; itself when it carries no
    distortion."""
    import cv2

    distortion = capture.distortion
    if distortion is None or distortion.is_identity:
        return Capture(capture.intrinsics, capture.frames, capture.source)
    map_u, map_v = distorted_pixels(capture.intrinsics, distortion)
    frames = [
        Frame(
            cv2.remap(f.color, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE),
            cv2.remap(f.depth, map_u, map_v, cv2.INTER_NEAREST, borderValue=0),
            f.name,
            f.T_link_cam,
        )
        for f in capture.frames
    ]
    return Capture(capture.intrinsics, frames, capture.source)
