"""Merge the lifted taxels of registered views: one fused taxel per pad seen.

Observations of one kind closer than ``MERGE_M`` (a third of the pad pitch) in the common frame
are the same pad; the fused point is the inverse-variance weighted mean after dropping
observations far from the median, and the spread of the views is kept as ``std_m``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from skincal.geometry.records import FramedRecord
from skincal.recon.lift import LiftedTaxels

MERGE_M = 2.2e-3


@dataclass(frozen=True)
class FusedTaxels(FramedRecord):
    """Pads seen, in frame ``frame``.

    ``points`` (M, 3) float64 metres; ``normals`` (M, 3) unit, outward (towards the cameras);
    ``kind`` (M,) 'taxel' | 'thermal'; ``n_views`` (M,) int views that saw the pad;
    ``std_m`` (M,) spread of the views' points, metres (NaN with one view); ``sigma_m`` (M,)
    one-sigma uncertainty of the fused point, metres; ``score`` (M,) best detection score;
    ``observation_index`` (N,) int the fused pad of every input observation (-1: dropped).
    """

    points: np.ndarray
    normals: np.ndarray
    kind: np.ndarray
    n_views: np.ndarray
    std_m: np.ndarray
    sigma_m: np.ndarray
    score: np.ndarray
    observation_index: np.ndarray

    NOT_ROWS = ("observation_index",)  # one entry per input observation
    LENGTHS = ("std_m", "sigma_m")

    def of_kind(self, kind: str) -> np.ndarray:
        """Indices (K,) int of the fused pads of ``kind``."""
        return np.flatnonzero(self.kind == kind)

    @classmethod
    def empty(cls, frame: str) -> FusedTaxels:
        none = np.zeros(0)
        return cls(
            frame,
            np.zeros((0, 3)),
            np.zeros((0, 3)),
            np.zeros(0, dtype="<U7"),
            np.zeros(0, int),
            none,
            none,
            none,
            np.zeros(0, int),
        )


def _clusters(points: np.ndarray, views: np.ndarray, radius: float) -> np.ndarray:
    """Cluster label (N,) int: connected components of pairs within ``radius`` from
    different views (two detections of one view are two pads, by the detector's NMS)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    if len(pairs):
        pairs = pairs[views[pairs[:, 0]] != views[pairs[:, 1]]]
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def fuse_taxels(observations: LiftedTaxels) -> FusedTaxels:
    """Fuse ``observations`` already expressed in one common frame (theirs is the result's)."""
    frame = observations.frame
    n = len(observations)
    index = np.full(n, -1, dtype=int)
    rows = []
    for kind in ("taxel", "thermal"):
        mine = np.flatnonzero(observations.kind == kind)
        if not len(mine):
            continue
        labels = _clusters(observations.points[mine], observations.view[mine], MERGE_M)
        order = np.argsort(labels, kind="stable")
        bounds = np.flatnonzero(np.diff(labels[order])) + 1
        for group in np.split(mine[order], bounds):
            p = observations.points[group]
            median = np.median(p, axis=0)
            keep = group[np.linalg.norm(p - median, axis=1) < MERGE_M]
            if not len(keep):
                keep = group
            w = 1.0 / np.maximum(observations.sigma_m[keep], 1e-5) ** 2
            point = (observations.points[keep] * w[:, None]).sum(axis=0) / w.sum()
            normal = (observations.normals[keep] * w[:, None]).sum(axis=0)
            normal /= max(np.linalg.norm(normal), 1e-12)
            views = len(np.unique(observations.view[keep]))
            spread = (
                float(np.sqrt(np.mean(np.sum((observations.points[keep] - point) ** 2, axis=1))))
                if views > 1
                else np.nan
            )
            index[keep] = len(rows)
            rows.append(
                (
                    point,
                    normal,
                    kind,
                    views,
                    spread,
                    float(1.0 / np.sqrt(w.sum())),
                    float(observations.score[keep].max()),
                )
            )
    if not rows:
        return replace(FusedTaxels.empty(frame), observation_index=index)
    points, normals, kinds, views, spread, sigma, score = zip(*rows, strict=True)
    return FusedTaxels(
        frame,
        np.array(points),
        np.array(normals),
        np.array(kinds),
        np.array(views, dtype=int),
        np.array(spread, dtype=float),
        np.array(sigma, dtype=float),
        np.array(score, dtype=float),
        index,
    )
