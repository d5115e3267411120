"""Resolving each module's in-plane angle from the 2D layout and 3D module frames.

A module frame (from a URDF, a mirrored model or a positions file) fixes the module's reference
point and normal; its x axis is not reliable (URDF frames: only modulo 60 degrees). The 2D layout
says where the neighbours are: the angle that turns the layout's neighbour offsets onto the
neighbours' 3D offsets, projected into the module's tangent plane, is the rotation from layout
axes to the module's tangent axes. The pads then follow from the ``.ini`` orientation and mirror.
Modules without usable neighbours take the layout axes propagated from the nearest placed module.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.geometry.transforms import wrap_angle
from skincal.model.module_geometry import GUI_UNIT_M

NEIGHBOUR_RADIUS_FACTOR = 1.45  # x median nearest-neighbour distance: first ring only
OUTLIER_DEG = 20.0  # neighbours disagreeing more than this with the consensus are ignored
EDGE_TOLERANCE_GUI = 4.0  # |3D distance - layout distance| above this marks an edge broken


@dataclass(frozen=True)
class InPlaneEstimate:
    """``angle_rad``: rotation from layout axes (after ``handedness``) to the module frame's
    tangent axes; ``residual_gui``: rms misfit of the used neighbour offsets (GUI units);
    ``outliers``: neighbour ids whose direction disagreed."""

    angle_rad: float
    method: str
    neighbours: tuple[int, ...]
    outliers: tuple[int, ...]
    residual_gui: float


def neighbour_radius(centres_gui: np.ndarray) -> float:
    """Search radius for the first ring of neighbours, from the layout's own spacing."""
    if len(centres_gui) < 2:
        return 0.0
    d = np.linalg.norm(centres_gui[:, None] - centres_gui[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    return float(np.median(d.min(axis=1)) * NEIGHBOUR_RADIUS_FACTOR)


def layout_neighbours(centres_gui: np.ndarray, radius: float | None = None) -> list[np.ndarray]:
    """For each module, indices of its first-ring neighbours in the layout."""
    radius = neighbour_radius(centres_gui) if radius is None else radius
    d = np.linalg.norm(centres_gui[:, None] - centres_gui[None], axis=-1)
    return [np.flatnonzero((row > 0) & (row <= radius)) for row in d]


def _circular_consensus(angles: np.ndarray, weights: np.ndarray) -> tuple[float, np.ndarray]:
    """Robust circular mean: the member closest to all others, then the mean of its inliers."""
    diffs = np.abs(wrap_angle(angles[:, None] - angles[None]))
    medoid = angles[np.argmin((diffs * weights[None]).sum(axis=1))]
    inliers = np.abs(wrap_angle(angles - medoid)) <= np.radians(OUTLIER_DEG)
    offsets = wrap_angle(angles[inliers] - medoid)
    mean = medoid + np.average(offsets, weights=weights[inliers])
    return float(wrap_angle(mean)), inliers


def _tangent_offsets(T_frame_module: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(K, 2) offsets of ``points`` (K, 3) in the module's tangent plane, GUI units."""
    local = (points - T_frame_module[:3, 3]) @ T_frame_module[:3, :3]
    return local[:, :2] / GUI_UNIT_M


def misplaced_modules(centres_gui: np.ndarray, centres_3d: np.ndarray) -> np.ndarray:
    """(M,) bool: modules whose 3D distances to their layout neighbours are wrong.

    Distances do not depend on the unknown angles, so a swapped or misplaced module shows up
    here whatever the frames' axes. Greedy: mark the module with the largest share of broken
    edges, drop its edges, repeat until no broken edge is left, so that the neighbours of a
    misplaced module keep their intact edges (swaps keep the edge between the two swapped).
    """
    neighbours = layout_neighbours(centres_gui)
    edges = {(m, int(j)) for m, nb in enumerate(neighbours) for j in nb if m < j}
    broken = {}
    for m, j in edges:
        d2 = np.linalg.norm(centres_gui[j] - centres_gui[m])
        d3 = np.linalg.norm(centres_3d[j] - centres_3d[m]) / GUI_UNIT_M
        broken[(m, j)] = abs(d3 - d2) > EDGE_TOLERANCE_GUI
    bad = np.zeros(len(centres_gui), dtype=bool)
    while any(broken[e] for e in edges):
        scores = {}
        for m in range(len(centres_gui)):
            mine = [e for e in edges if m in e]
            n_broken = sum(broken[e] for e in mine)
            if n_broken:
                scores[m] = (n_broken / len(mine), n_broken)
        worst = max(scores, key=scores.get)
        bad[worst] = True
        edges = {e for e in edges if worst not in e}
    return bad


def _flip(handedness: int) -> np.ndarray:
    return np.diag([float(handedness), 1.0])


def layout_handedness(centres_gui: np.ndarray, T_frame_modules: np.ndarray) -> int:
    """+1 if the layout shows the skin as seen from outside (a rotation maps it onto the
    tangent planes), -1 if it is a mirror view; decided by all modules together."""
    neighbours = layout_neighbours(centres_gui)
    score = {1: 0.0, -1: 0.0}
    for m, nb in enumerate(neighbours):
        if len(nb) < 2:
            continue
        d3 = _tangent_offsets(T_frame_modules[m], T_frame_modules[nb, :3, 3])
        for h in (1, -1):
            d2 = (centres_gui[nb] - centres_gui[m]) @ _flip(h)
            H = d2.T @ d3
            U, _, Vt = np.linalg.svd(H)
            R = Vt.T @ np.diag([1.0, np.sign(np.linalg.det(Vt.T @ U.T))]) @ U.T
            score[h] += float(np.linalg.norm(d2 @ R.T - d3, axis=1).sum())
    return 1 if score[1] <= score[-1] else -1


def resolve_in_plane_angles(
    centres_gui: np.ndarray,
    T_frame_modules: np.ndarray,
    module_ids: np.ndarray,
    handedness: int = 1,
) -> list[InPlaneEstimate]:
    """One ``InPlaneEstimate`` per module.

    ``centres_gui`` (M, 2) layout reference points; ``T_frame_modules`` (M, 4, 4) module frames
    (z = outward normal) in a common frame, metres; ``module_ids`` (M,) for reporting.
    """
    centres_gui = np.asarray(centres_gui, dtype=float)
    n = len(centres_gui)
    neighbours = layout_neighbours(centres_gui)
    misplaced = misplaced_modules(centres_gui, T_frame_modules[:, :3, 3])
    flip = _flip(handedness)
    estimates: list[InPlaneEstimate | None] = [None] * n
    for m in range(n):
        # A misplaced neighbour says nothing about this module's angle: leave it out.
        nb = neighbours[m][~misplaced[neighbours[m]]] if not misplaced[m] else neighbours[m]
        if len(nb) == 0:
            continue
        d2 = (centres_gui[nb] - centres_gui[m]) @ flip
        d3 = _tangent_offsets(T_frame_modules[m], T_frame_modules[nb, :3, 3])
        angles = np.arctan2(d3[:, 1], d3[:, 0]) - np.arctan2(d2[:, 1], d2[:, 0])
        weights = np.linalg.norm(d2, axis=1)
        angle, inliers = _circular_consensus(angles, weights)
        c, s = np.cos(angle), np.sin(angle)
        residual = np.linalg.norm(d2[inliers] @ np.array([[c, -s], [s, c]]).T - d3[inliers], axis=1)
        estimates[m] = InPlaneEstimate(
            angle_rad=angle,
            method="layout-neighbours",
            neighbours=tuple(int(module_ids[j]) for j in nb[inliers]),
            outliers=tuple(int(module_ids[j]) for j in nb[~inliers]),
            residual_gui=float(np.sqrt(np.mean(residual**2))),
        )
    # Modules without neighbours: carry the layout's x axis over from the nearest placed module.
    placed = [m for m in range(n) if estimates[m] is not None]
    for m in range(n):
        if estimates[m] is not None:
            continue
        if not placed:
            estimates[m] = InPlaneEstimate(0.0, "frame-axis (no neighbours)", (), (), float("nan"))
            continue
        donor = min(placed, key=lambda j: np.linalg.norm(centres_gui[j] - centres_gui[m]))
        a = estimates[donor].angle_rad
        layout_x_in_frame = T_frame_modules[donor, :3, :3] @ np.array([np.cos(a), np.sin(a), 0.0])
        local = T_frame_modules[m, :3, :3].T @ layout_x_in_frame
        estimates[m] = InPlaneEstimate(
            float(np.arctan2(local[1], local[0])),
            f"propagated from module {int(module_ids[donor])}",
            (),
            (),
            float("nan"),
        )
    return estimates  # type: ignore[return-value]
