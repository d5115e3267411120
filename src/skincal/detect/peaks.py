"""Peaks of a score map: non-maximum suppression and sub-pixel centres."""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def find_peaks(
    score: np.ndarray, threshold: float, radius_px: float, local_px: int | None = None
) -> np.ndarray:
    """(N, 2) integer (x, y) of local maxima above ``threshold``, no two closer than
    ``radius_px`` (greedy, highest first). A local maximum is the highest pixel of the
    ``local_px`` square around it (default: the square around the ``radius_px`` disc, so a
    weaker peak on a stronger one's slope inside that square is not one). "Nothing found" is
    an empty (0, 2) array."""
    size = int(2 * np.ceil(radius_px) + 1) if local_px is None else int(local_px)
    local = (score == ndimage.maximum_filter(score, size=size, mode="constant")) & (
        score > threshold
    )
    ys, xs = np.nonzero(local)
    if not len(xs):
        return np.zeros((0, 2), dtype=int)
    order = np.argsort(-score[ys, xs])
    points = np.c_[xs, ys][order]
    return points[_greedy_suppression(points, radius_px)]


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
    """Score-weighted centroid over a (2 half + 1)^2 window at each peak -> (N, 2) float."""
    if not len(peaks):
        return np.zeros((0, 2))
    h, w = score.shape
    out = np.zeros((len(peaks), 2))
    for k, (x, y) in enumerate(peaks):
        x0, x1 = max(0, x - half), min(w, x + half + 1)
        y0, y1 = max(0, y - half), min(h, y + half + 1)
        patch = score[y0:y1, x0:x1]
        weights = np.clip(patch - 0.5 * patch.max(), 0, None)
        yy, xx = np.mgrid[y0:y1, x0:x1]
        total = weights.sum()
        out[k] = (
            (x, y) if total <= 0 else ((weights * xx).sum() / total, (weights * yy).sum() / total)
        )
    return out
