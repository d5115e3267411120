"""Nearest neighbours of the same kind (taxel with taxel, thermal pad with thermal pad)."""

from __future__ import annotations

import numpy as np


class SameKindIndex:
    """KD-trees of ``points`` (N, 3) by ``kind`` (N,) labels, built once, queried often."""

    def __init__(self, points: np.ndarray, kind: np.ndarray) -> None:
        from scipy.spatial import cKDTree

        points = np.asarray(points, float)
        kind = np.asarray(kind)
        self.rows = {k: np.flatnonzero(kind == k) for k in np.unique(kind)}
        self.trees = {k: cKDTree(points[rows]) for k, rows in self.rows.items()}

    def query(self, points: np.ndarray, kind: np.ndarray, radius: float):
        """For each of ``points`` (M, 3) of ``kind`` (M,): the row (M,) int of the nearest
        indexed point of the same kind within ``radius`` (-1: none) and its distance (M,)
        (inf: none)."""
        points = np.asarray(points, float)
        kind = np.asarray(kind)
        rows = np.full(len(points), -1)
        distance = np.full(len(points), np.inf)
        for k, tree in self.trees.items():
            mine = np.flatnonzero(kind == k)
            if not len(mine):
                continue
            d, j = tree.query(points[mine], distance_upper_bound=radius)
            good = np.isfinite(d)
            rows[mine[good]] = self.rows[k][j[good]]
            distance[mine[good]] = d[good]
        return rows, distance
