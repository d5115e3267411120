"""Register the fused pads to a 3D prior (a model from URDF module frames, an older
calibration) with no initial guess.

Global: every pairing of a well-seen observed module with a prior module is a full pose
hypothesis (a module's pads fix its frame); the hypothesis that brings the most pads within
``tolerance`` of a prior pad of the same kind wins. Partial views are no problem: one module
seen is enough to propose. Fine: a trimmed rigid fit on nearest pads of the same kind,
tolerance shrinking. A prior may be wrong in places (swapped, turned or remounted modules):
those pads fall out of the trim and are reported by the identification, not fitted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.geometry.fit import fit_rigid
from skincal.geometry.pairs import SameKindIndex
from skincal.geometry.transforms import invert_transform
from skincal.identify.modules import ObservedModule
from skincal.model.skin_model import SkinModel

TOLERANCE_M = 3.0e-3  # prior pads may be off by the remounting and the frames' offsets
MIN_INLIERS = 8


@dataclass(frozen=True)
class PriorRegistration:
    """``T_prior_ref`` (4, 4) maps fused pads into the prior's frame.

    ``converged`` false with ``reason`` when no hypothesis explained enough pads;
    ``inliers`` pads within the final tolerance; ``rms_m`` their rms distance, metres;
    ``iterations`` of the fine fit; ``hypotheses`` pose hypotheses scored."""

    T_prior_ref: np.ndarray
    converged: bool
    inliers: int
    rms_m: float
    iterations: int
    hypotheses: int
    reason: str = ""

    def __bool__(self) -> bool:
        return self.converged


def prior_index(prior: SkinModel) -> SameKindIndex:
    """The prior's pads by kind, for ``nearest_prior_rows`` (build it once per prior)."""
    return SameKindIndex(prior.positions, np.where(prior.thermal, "thermal", "taxel"))


def nearest_prior_rows(points, kind, index: SameKindIndex, T_prior_ref, tolerance=TOLERANCE_M):
    """Row of the prior nearest to each pad (N,) int, -1 beyond ``tolerance``; distances (N,)."""
    moved = points @ T_prior_ref[:3, :3].T + T_prior_ref[:3, 3]
    return index.query(moved, kind, tolerance)


def register_to_prior(
    modules: list[ObservedModule],
    points: np.ndarray,
    kind: np.ndarray,
    prior: SkinModel,
    seeds: int = 8,
    tolerance: float = TOLERANCE_M,
) -> PriorRegistration:
    """Fused pads ``points`` (N, 3) of ``kind`` (N,) with their ``modules`` onto ``prior``."""
    frames = [p.T_frame_module for p in prior.placements.values()]
    if not modules or not frames:
        reason = "no module found in the views" if not modules else "the prior has no modules"
        return PriorRegistration(np.eye(4), False, 0, np.inf, 0, 0, reason)
    index = prior_index(prior)
    seeds_used = sorted(modules, key=lambda m: (m.ambiguous, -m.score))[:seeds]
    best = (-1.0, np.eye(4))
    count = 0
    for module in seeds_used:
        labellings = module.labellings if module.ambiguous else module.labellings[:1]
        for T_ref_module, _, _ in labellings:
            T_module_ref = invert_transform(T_ref_module)
            for T_prior_module in frames:
                T = T_prior_module @ T_module_ref
                _, distance = nearest_prior_rows(points, kind, index, T, tolerance)
                score = float(np.sum(1.0 - (distance[np.isfinite(distance)] / tolerance) ** 2))
                count += 1
                if score > best[0]:
                    best = (score, T)
    T = best[1]
    inliers, rms, iterations = 0, np.inf, 0
    for limit in (tolerance, tolerance, 0.75 * tolerance, 0.5 * tolerance):
        rows, distance = nearest_prior_rows(points, kind, index, T, limit)
        good = rows >= 0
        if good.sum() < MIN_INLIERS:
            break
        fit = fit_rigid(points[good], prior.positions[rows[good]])
        T = fit.transform
        inliers, rms, iterations = int(good.sum()), fit.rms, iterations + 1
    if inliers < MIN_INLIERS:
        return PriorRegistration(
            T,
            False,
            inliers,
            rms,
            iterations,
            count,
            f"only {inliers} pads lie within {tolerance * 1e3:.1f} mm of the prior's "
            f"(need {MIN_INLIERS}): is it the prior of this part?",
        )
    return PriorRegistration(T, True, inliers, rms, iterations, count)
