"""The depth scale at which views of known poses agree.

With known camera poses the views are placed by them, not registered to each other; a depth
``s`` times too long then moves each view's points along its own rays, and views from
different places no longer meet: the same pad lands ``(s - 1)`` times the cameras' baseline
apart. The scale that brings the views' taxels back together is the depth's error.
"""

from __future__ import annotations

import numpy as np

SCALES = np.linspace(0.95, 1.05, 201)  # candidate scales, 0.05 % apart


def depth_scale_from_poses(
    points_cam: list[np.ndarray], T_link_cam: list[np.ndarray], pitch_m: float
) -> float | None:
    """The factor (near 1) by which every view's depth must be multiplied for the taxels of
    the views, ``points_cam`` (N_i, 3) metres each placed by its ``T_link_cam`` (4, 4), to
    coincide; None with fewer than two views of 10 taxels each. ``pitch_m``: the pads' pitch;
    a taxel further than half of it from any of another view's has no counterpart there, and
    costs no more than that."""
    match_m = pitch_m / 2
    from scipy.spatial import cKDTree

    views = [(p, T) for p, T in zip(points_cam, T_link_cam, strict=True) if len(p) >= 10]
    if len(views) < 2:
        return None

    def cost(scale: float) -> float:
        placed = [(scale * p) @ T[:3, :3].T + T[:3, 3] for p, T in views]
        total = 0.0
        for i in range(len(placed)):
            for j in range(i + 1, len(placed)):
                d, _ = cKDTree(placed[j]).query(placed[i])
                near = np.minimum(d, match_m)
                total += float(np.sum(near * near))
        return total

    costs = np.array([cost(s) for s in SCALES])
    best = int(np.argmin(costs))
    if best in (0, len(SCALES) - 1):
        return float(SCALES[best])
    # the parabola through the best candidate and its neighbours
    c0, c1, c2 = costs[best - 1 : best + 2]
    curvature = c0 - 2 * c1 + c2
    step = SCALES[1] - SCALES[0]
    shift = 0.5 * (c0 - c2) / curvature if curvature > 0 else 0.0
    return float(SCALES[best] + np.clip(shift, -1, 1) * step)
