"""Peaks of a score map: non-maximum suppression and sub-pixel centres."""

from __future__ import annotations

import numpy as np


def find_peaks(
    score: np.ndarray, threshold: float, radius_px: float, local_px: int | None = None
) -> np.ndarray:
    """(N, 2) integer (x, y) of local maxima above ``threshold``, no two closer than
    ``radius_px`` (greedy, highest first). A local maximum is the highest pixel of the
    ``local_px`` square around it (default: the square around the ``radius_px`` disc, so a
    weaker peak on a stronger one's slope inside that square is not one). "Nothing found" is
    an empty (0, 2) array."""
    size = int(2 * np.ceil(radius_px) + 1) if local_px is None else int(local_px)
    points = local_maxima(score, threshold, size)
    if not len(points):
        return points
    order = np.argsort(-score[points[:, 1], points[:, 0]])
    points = points[order]
    return points[_greedy_suppression(points, radius_px)]


def local_maxima(score: np.ndarray, threshold: float, size: int) -> np.ndarray:
    """(N, 2) integer (x, y) of the pixels above ``threshold`` that are the highest of the
    ``size`` square around them, in row order; an empty (0, 2) array where there are none."""
    # only the box around the pixels above the threshold: a pixel outside it cannot be higher
    # than one inside, so the maxima are the same as over the whole map (which is mostly 0)
    import cv2

    ys, xs = np.nonzero(score > threshold)
    if not len(xs):
        return np.zeros((0, 2), dtype=int)
    x0, y0 = xs.min(), ys.min()
    box = np.ascontiguousarray(score[y0 : ys.max() + 1, x0 : xs.max() + 1])
    # the square's maximum, 0 beyond the map: OpenCV's dilation, the same values as
    # scipy.ndimage.maximum_filter(mode="constant") ten times faster
    highest = cv2.dilate(
        box, np.ones((size, size), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0
    )
    local = (box == highest) & (box > threshold)
    ys, xs = np.nonzero(local)
    return np.c_[xs + x0, ys + y0]


def _greedy_suppression(points: np.ndarray, radius_px: float) -> list[int]:
    """Indices kept from ``points`` (N, 2), strongest first: each suppresses the later ones
    within ``radius_px``."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    kept: list[int] = []
    suppressed = np.zeros(len(points), bool)
    for i in range(len(points)):
        if suppressed[i]:
            continue
        kept.append(i)
        for j in tree.query_ball_point(points[i], radius_px):
            if j != i:
                suppressed[j] = True
    return kept


def suppress_close(uv: np.ndarray, score: np.ndarray, radius_px: float) -> np.ndarray:
    """(N,) bool: the points ``uv`` (N, 2) pixels that no stronger point lies within
    ``radius_px`` of, after the stronger ones' own suppression (greedy, highest first)."""
    keep = np.zeros(len(uv), bool)
    if not len(uv):
        return keep
    order = np.argsort(-np.asarray(score), kind="stable")
    keep[order[_greedy_suppression(np.asarray(uv, float)[order], radius_px)]] = True
    return keep


def subpixel(score: np.ndarray, peaks: np.ndarray, half: int = 2) -> np.ndarray:
    """Score-weighted centroid over a (2 half + 1)^2 window at each peak -> (N, 2) float.

    Weights are the scores above half the window's highest; window cells past the map's edge
    weigh nothing."""
    if not len(peaks):
        return np.zeros((0, 2))
    h, w = score.shape
    offsets = np.arange(-half, half + 1)
    xx = peaks[:, 0, None, None] + offsets[None, None, :]  # (N, 1, K)
    yy = peaks[:, 1, None, None] + offsets[None, :, None]  # (N, K, 1)
    inside = (xx >= 0) & (xx < w) & (yy >= 0) & (yy < h)  # (N, K, K)
    patch = np.where(inside, score[np.clip(yy, 0, h - 1), np.clip(xx, 0, w - 1)], -np.inf)
    weights = np.clip(patch - 0.5 * patch.max(axis=(1, 2), keepdims=True), 0, None)
    weights = np.where(inside, weights, 0.0)
    total = weights.sum(axis=(1, 2))
    safe = np.where(total > 0, total, 1.0)
    u = (weights * xx).sum(axis=(1, 2)) / safe
    v = (weights * yy).sum(axis=(1, 2)) / safe
    return np.where((total > 0)[:, None], np.c_[u, v], peaks.astype(float))


def toward_nearest_peak(
    score: np.ndarray, uv: np.ndarray, radius_px: float, share: float, min_score: float
) -> np.ndarray:
    """(N, 2) float64, in the map's pixels: the points ``uv`` (N, 2) each moved ``share`` of
    the way to the sub-pixel centre (``subpixel``) of the nearest 3 x 3 maximum of ``score``
    (H, W) above ``min_score`` within ``radius_px``; a point with no such maximum there stays.
    "Nothing given" is an empty (0, 2) array."""
    from scipy.spatial import cKDTree

    if score.ndim != 2:
        raise ValueError(f"score must be (H, W), got {score.shape}")
    if radius_px <= 0:
        raise ValueError(f"radius_px must be positive, got {radius_px}")
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"share must be in [0, 1], got {share}")
    uv = np.asarray(uv, float).reshape(-1, 2).copy()
    peaks = local_maxima(score, min_score, 3)
    if not len(uv) or not len(peaks):
        return uv
    centres = subpixel(score, peaks)
    distance, nearest = cKDTree(centres).query(uv, distance_upper_bound=radius_px)
    near = np.isfinite(distance)
    uv[near] += share * (centres[nearest[near]] - uv[near])
    return uv
