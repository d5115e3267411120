"""Lift 2D detections to 3D: a robust local plane of the aligned depth around each pad gives
the point (the pixel's ray cut with the plane), the surface normal and an uncertainty.

The plane, not the depth at the pixel, because single depth pixels carry the sensor's noise
(about 1 mm rms at 0.4 m), holes and flying pixels at edges; a disc of a few hundred pixels
averages the noise and the robust fit drops the pixels of another surface.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from skincal.capture.types import CameraIntrinsics
from skincal.geometry.records import FramedRecord

PLANE_RADIUS_M = 4.5e-3  # disc fitted around a pad: inside its neighbours (pitch 6.5 mm)
MAX_WINDOW_PX = 18  # half-size cap of the pixel window (close views)
MIN_SUPPORT = 12  # depth pixels a plane needs
OUTLIER_M = 1.5e-3  # farther than this from the plane: another surface or a flying pixel


@dataclass(frozen=True)
class LiftedTaxels(FramedRecord):
    """Detections lifted to 3D, in frame ``frame``: ``cam{view}`` as lifted, ``ref`` once
    registered (``FramedRecord``: ``transformed`` checks it).

    ``points`` (N, 3) float64 metres; ``normals`` (N, 3) unit, towards the camera that saw
    them; ``uv`` (N, 2) pixels of the detection; ``kind`` (N,) 'taxel' | 'thermal';
    ``score`` (N,); ``sigma_m`` (N,) one-sigma position uncertainty, metres; ``view`` (N,) int
    index of the frame; ``support`` (N,) int depth pixels in the plane fit.
    """

    points: np.ndarray
    normals: np.ndarray
    uv: np.ndarray
    kind: np.ndarray
    score: np.ndarray
    sigma_m: np.ndarray
    view: np.ndarray
    support: np.ndarray

    @classmethod
    def empty(cls, frame: str) -> LiftedTaxels:
        return cls(
            frame,
            np.zeros((0, 3)),
            np.zeros((0, 3)),
            np.zeros((0, 2)),
            np.zeros(0, dtype="<U7"),
            np.zeros(0),
            np.zeros(0),
            np.zeros(0, int),
            np.zeros(0, int),
        )


def camera_frame(view: int) -> str:
    """The name of view ``view``'s camera frame in records (``cam0``, ``cam1``, ...)."""
    return f"cam{view}"


def depth_points(depth: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """(H, W, 3) camera-frame points of a depth image, metres; z = 0 where there is no data."""
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    x = (u - intrinsics.cx) / intrinsics.fx * depth
    y = (v - intrinsics.cy) / intrinsics.fy * depth
    return np.stack([x, y, depth], axis=-1)


def _robust_planes(points: np.ndarray, valid: np.ndarray, iterations: int = 3):
    """Planes through (N, M, 3) samples where ``valid`` (N, M): centroids (N, 3), unit normals
    (N, 3), residual rms (N,), inlier counts (N,) int; a trimmed refit drops far samples."""
    weights = valid.astype(float)
    for _ in range(iterations):
        count = weights.sum(axis=1)
        safe = np.maximum(count, 1.0)
        centroid = (points * weights[..., None]).sum(axis=1) / safe[:, None]
        centred = (points - centroid[:, None]) * np.sqrt(weights)[..., None]
        cov = np.einsum("nmi,nmj->nij", centred, centred) / safe[:, None, None]
        _, vectors = np.linalg.eigh(cov)
        normal = vectors[:, :, 0]
        residual = np.einsum("nmi,ni->nm", points - centroid[:, None], normal)
        rms = np.sqrt((residual**2 * weights).sum(axis=1) / safe)
        limit = np.clip(2.5 * rms, 0.4e-3, OUTLIER_M)
        weights = (valid & (np.abs(residual) < limit[:, None])).astype(float)
    count = weights.sum(axis=1)
    residual = np.einsum("nmi,ni->nm", points - centroid[:, None], normal)
    rms = np.sqrt((residual**2 * weights).sum(axis=1) / np.maximum(count, 1.0))
    return centroid, normal, rms, count.astype(int)


def _pad_distances(depth: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(N,) metres: the median valid depth in a 7 x 7 window around each pad's pixel (the
    pixel may be a hole); NaN where the window has none."""
    h, w = depth.shape
    n = len(rows)
    small = np.arange(-3, 4)
    rr = np.clip(rows[:, None, None] + small[None, :, None], 0, h - 1)
    cc = np.clip(cols[:, None, None] + small[None, None, :], 0, w - 1)
    near = depth[rr, cc].reshape(n, -1).astype(float)
    near[near <= 0] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a window of holes: NaN, dropped below
        z0 = np.nanmedian(near, axis=1)
    return z0


def _window_samples(
    depth: np.ndarray, rows: np.ndarray, cols: np.ndarray, half: int, intrinsics
) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points (N, M, 3) metres of the (2 half + 1)^2 = M depth pixels around each
    pad, and their depths (N, M) (0: no data)."""
    h, w = depth.shape
    n = len(rows)
    offsets = np.arange(-half, half + 1)
    rr = np.clip(rows[:, None, None] + offsets[None, :, None], 0, h - 1)
    cc = np.clip(cols[:, None, None] + offsets[None, None, :], 0, w - 1)
    rr, cc = (a.reshape(n, -1) for a in np.broadcast_arrays(rr, cc))
    z = depth[rr, cc].astype(float)
    x = (cc - intrinsics.cx) / intrinsics.fx * z
    y = (rr - intrinsics.cy) / intrinsics.fy * z
    return np.stack([x, y, z], axis=-1), z


def _pixel_rays(uv: np.ndarray, intrinsics) -> np.ndarray:
    """(N, 3) rays (z = 1) through the pixels ``uv`` (N, 2), camera frame."""
    ray = np.c_[
        (uv[:, 0] - intrinsics.cx) / intrinsics.fx, (uv[:, 1] - intrinsics.cy) / intrinsics.fy
    ]
    return np.c_[ray, np.ones(len(uv))]


def _cut_rays_with_planes(ray: np.ndarray, centroid: np.ndarray, normal: np.ndarray):
    """The rays (N, 3) cut with the planes (centroids, normals (N, 3)): normals turned towards
    the camera (N, 3), ray-normal cosines (N,) (<= 0), ray scales (N,) and points (N, 3)."""
    facing = np.einsum("ni,ni->n", ray, normal)
    normal = np.where((facing > 0)[:, None], -normal, normal)
    facing = -np.abs(facing)
    with np.errstate(all="ignore"):
        s = np.einsum("ni,ni->n", centroid, normal) / np.einsum("ni,ni->n", ray, normal)
    return normal, facing, s, ray * s[:, None]


def lift_detections(
    uv: np.ndarray,
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    kind: np.ndarray | None = None,
    score: np.ndarray | None = None,
    view: int = 0,
    radius_m: float = PLANE_RADIUS_M,
) -> LiftedTaxels:
    """Lift ``uv`` (N, 2) pixels to 3D in view ``view``'s camera frame (``cam{view}``) using
    ``depth`` (H, W) metres.

    Detections without enough valid depth around them (holes, glare, edges) are dropped; the
    result keeps the rows that could be lifted, in order. Nothing lifted: an empty result.
    """
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    n = len(uv)
    kind = np.full(n, "taxel") if kind is None else np.asarray(kind)
    score = np.ones(n) if score is None else np.asarray(score, float)
    if n == 0:
        return LiftedTaxels.empty(camera_frame(view))
    h, w = depth.shape
    cols = np.clip(np.rint(uv[:, 0]).astype(int), 0, w - 1)
    rows = np.clip(np.rint(uv[:, 1]).astype(int), 0, h - 1)
    z0 = _pad_distances(depth, rows, cols)
    ok = np.isfinite(z0)
    if not ok.any():
        return LiftedTaxels.empty(camera_frame(view))
    half = int(np.clip(np.ceil(intrinsics.fx * radius_m / np.median(z0[ok])), 3, MAX_WINDOW_PX))
    samples, z = _window_samples(depth, rows, cols, half, intrinsics)
    ray = _pixel_rays(uv, intrinsics)
    rough = ray * np.nan_to_num(z0)[:, None]
    inside = np.linalg.norm(samples - rough[:, None], axis=-1) < radius_m
    valid = (z > 0) & inside & ok[:, None]
    centroid, normal, rms, support = _robust_planes(samples, valid)
    # the ray through the detected pixel cut with the plane
    normal, facing, s, points = _cut_rays_with_planes(ray, centroid, normal)
    cos_incidence = np.abs(facing) / np.linalg.norm(ray, axis=1)
    keep = (
        ok
        & (support >= MIN_SUPPORT)
        & (cos_incidence > np.cos(np.radians(80)))
        & np.isfinite(points).all(axis=1)
        & (np.linalg.norm(points - rough, axis=1) < 3 * radius_m)
    )
    # noise of the plane's offset, plus the pixel's localisation (0.4 px) along the surface
    sigma = np.sqrt(
        (rms / np.sqrt(np.maximum(support, 1))) ** 2
        + (0.4 * s / intrinsics.fx / cos_incidence) ** 2
    )
    return LiftedTaxels(
        camera_frame(view),
        points[keep],
        normal[keep],
        uv[keep],
        kind[keep],
        score[keep],
        sigma[keep],
        np.full(int(keep.sum()), view, dtype=int),
        support[keep],
    )
