"""Calibrated taxels back into the views they were seen from: the pixels where a view shows
each taxel, for labels (relabelling a capture from its own calibration)."""

from __future__ import annotations

import numpy as np

from skincal.capture.types import CameraIntrinsics
from skincal.geometry.transforms import apply_transform, invert_transform, rotate_vectors

# a taxel faces the camera when its normal is within this angle of the direction to it;
# beyond it the pad is too foreshortened to be a clean label (the detector's benchmarks count
# recall up to 60 degrees of incidence)
MAX_INCIDENCE_DEG = 70.0
# the depth at a taxel's pixel agrees with its distance to this much, else something is in
# front of it (the sensor's noise at 0.5 m is about a millimetre)
OCCLUSION_TOLERANCE_M = 4e-3


def visible_pixels(
    points_link: np.ndarray,
    normals_link: np.ndarray,
    T_link_cam: np.ndarray,
    intrinsics: CameraIntrinsics,
    depth: np.ndarray | None = None,
    border_px: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Pixels ``(M, 2)`` float64 (u, v) of the taxels ``points_link`` (N, 3) metres, with
    unit ``normals_link`` (N, 3), that the camera at ``T_link_cam`` (4, 4) sees, and their
    indices ``(M,)`` int into ``points_link``.

    Seen: in front of the camera, inside the image by ``border_px``, facing it within
    ``MAX_INCIDENCE_DEG``, and, where ``depth`` (H, W) float32 metres has a value at the
    pixel, not behind a nearer surface (``OCCLUSION_TOLERANCE_M``). Nothing seen: empty
    arrays of the right shapes."""
    points_link = np.asarray(points_link, float).reshape(-1, 3)
    normals_link = np.asarray(normals_link, float).reshape(-1, 3)
    T_cam_link = invert_transform(np.asarray(T_link_cam, float))
    points_cam = apply_transform(T_cam_link, points_link)
    normals_cam = rotate_vectors(T_cam_link, normals_link)
    z = points_cam[:, 2]
    front = z > 1e-6
    uv = np.full((len(points_cam), 2), -1.0)
    uv[front] = intrinsics.project(points_cam[front])
    inside = (
        front
        & (uv[:, 0] >= border_px)
        & (uv[:, 1] >= border_px)
        & (uv[:, 0] <= intrinsics.width - 1 - border_px)
        & (uv[:, 1] <= intrinsics.height - 1 - border_px)
    )
    to_camera = -points_cam / np.maximum(np.linalg.norm(points_cam, axis=1, keepdims=True), 1e-12)
    facing = np.einsum("ij,ij->i", normals_cam, to_camera) >= np.cos(np.radians(MAX_INCIDENCE_DEG))
    seen = inside & facing
    if depth is not None and seen.any():
        rows = np.clip(np.round(uv[seen, 1]).astype(int), 0, depth.shape[0] - 1)
        cols = np.clip(np.round(uv[seen, 0]).astype(int), 0, depth.shape[1] - 1)
        measured = depth[rows, cols].astype(float)
        # the measured depth is along the optical axis, as z is
        hidden = (measured > 0) & (measured < z[seen] - OCCLUSION_TOLERANCE_M)
        seen[np.flatnonzero(seen)[hidden]] = False
    index = np.flatnonzero(seen)
    return uv[index].reshape(-1, 2), index
