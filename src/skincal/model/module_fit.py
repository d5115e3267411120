"""Fitting a module's known pad pattern onto its pads' 3D positions.

Gives the module's pose, how rigid and flat the rows are, and whether the pattern appears
mirrored seen from outside (a physical module never is: it means a wrong row order or file).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.geometry.fit import fit_rigid
from skincal.model.module_geometry import ModuleGeometry

COLLAPSED_M = 0.5e-3  # pads closer than this to each other are copies, not taxels


@dataclass(frozen=True)
class ModuleFit:
    """``T_frame_module`` (4, 4) with z outward; residuals in mm; ``mirrored`` when the pattern
    only fits as its mirror image seen from outside; ``collapsed`` when rows are copies."""

    T_frame_module: np.ndarray
    rms_mm: float
    max_mm: float
    mirrored: bool
    collapsed: bool
    n_pads: int


def fit_module(
    points: np.ndarray, pads: np.ndarray, geometry: ModuleGeometry, outward: np.ndarray
) -> ModuleFit | None:
    """Fit ``geometry``'s pads ``pads`` (K,) onto ``points`` (K, 3) metres; None if K < 3.

    ``outward`` (3,) is the outward direction the module's normal should have.
    """
    points = np.asarray(points, dtype=float)
    pads = np.asarray(pads, dtype=int)
    if len(points) < 3:
        return None
    distances = np.linalg.norm(points[:, None] - points[None], axis=-1)
    np.fill_diagonal(distances, np.inf)
    collapsed = bool(np.mean(distances.min(axis=1) < COLLAPSED_M) > 0.5)
    offsets = np.c_[geometry.offsets_m[pads], np.zeros(len(pads))]
    fit = fit_rigid(offsets, points)
    T = fit.transform
    mirrored = bool(np.dot(T[:3, 2], outward) < 0)
    if mirrored:
        # Report the pose of the pattern's mirror image, with z outward.
        mirrored_offsets = offsets * np.array([-1.0, 1.0, 1.0])
        fit_m = fit_rigid(mirrored_offsets, points)
        T = fit_m.transform
        T[:3, 0] = -T[:3, 0]
        T[:3, 2] = -T[:3, 2]
    return ModuleFit(T, fit.rms * 1e3, fit.max * 1e3, mirrored, collapsed, len(points))
