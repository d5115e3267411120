"""Detections scored against the twin's truth: one-to-one matching of detected pad centres to
true ones, and per-frame recall and precision. Used by the tests, the benchmarks and the
training recipe alike."""

from __future__ import annotations

import numpy as np

MATCH_PX = 3.0  # a detection within this many pixels of a true pad centre finds it


def match(detected_uv: np.ndarray, truth_uv: np.ndarray, radius: float = MATCH_PX):
    """One-to-one greedy matching by distance: (detection index, truth index, distance)."""
    from scipy.spatial import cKDTree

    if not len(detected_uv) or not len(truth_uv):
        return np.zeros((0, 3))
    pairs = []
    tree = cKDTree(truth_uv)
    for i, (d, j) in enumerate(
        zip(*tree.query(detected_uv, k=3, distance_upper_bound=radius), strict=True)
    ):
        for dist, idx in zip(np.atleast_1d(d), np.atleast_1d(j), strict=True):
            if np.isfinite(dist):
                pairs.append((i, idx, dist))
    pairs.sort(key=lambda p: p[2])
    used_d, used_t, out = set(), set(), []
    for i, j, dist in pairs:
        if i not in used_d and j not in used_t:
            used_d.add(i)
            used_t.add(j)
            out.append((i, j, dist))
    return np.array(out).reshape(-1, 3)


def evaluate_frame(uv: np.ndarray, seen: dict, max_incidence_deg: float = 60.0):
    """Detections ``uv`` (N, 2) against one truth frame: (matched good, good, matched any,
    detections, centre errors). Recall counts visible taxels up to ``max_incidence_deg``;
    precision counts a detection right when it matches any visible taxel."""
    good = np.array(
        [[v["u"], v["v"]] for v in seen["visible"] if v["incidence_deg"] <= max_incidence_deg]
    ).reshape(-1, 2)
    everything = np.array([[v["u"], v["v"]] for v in seen["visible"]]).reshape(-1, 2)
    pairs = match(uv, good)
    return len(pairs), len(good), len(match(uv, everything)), len(uv), list(pairs[:, 2])
