"""Metric self-calibration: the pads' pitch is fixed by the PCB, so the size of every measured
module against its pad pattern tells how much too long or short the capture's depth is.

A depth ``(1 + e)`` times too long lifts every point ``(1 + e)`` times too far from its
camera, and the registered views agree on it: the fused skin is the true skin scaled by
``1 + e`` about the reference camera. Each module's measured pads are fitted to its pattern by
a similarity; the scale of that fit, over the modules, estimates ``1 + e``. A focal length
error scales the image plane only, and shows up here too, in part.

A module is a flexible PCB: bent over a shell it keeps its lengths along the surface, so its
far pads are closer chord-wise than on the flat pattern (on a 40 mm radius, about 1 %). The
pattern is therefore bent as the module is before the fit: each module's measured pads give
its curvature (a height field ``z = u^T S u / 2`` over the pattern's plane), and the pattern is
laid on that surface without stretching (the surface's exponential map, to third order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.geometry.fit import fit_rigid
from skincal.model.layout import SkinLayout
from skincal.model.module_geometry import placed_offsets
from skincal.model.skin_model import SkinModel

MIN_PADS = 6  # measured taxels a module needs to weigh in (of 10)
BENDING_ROUNDS = 3  # curvature from the fit, then the fit on the bent pattern, in turn
MIN_MODULES = 5
TRIM = 0.1  # share of modules dropped at each end (mis-measured or mis-identified ones)


@dataclass(frozen=True)
class MetricScale:
    """``scale``: measured size / true size (1: the depth is right), ``std_error`` its
    standard error, over ``n_modules``; ``per_module`` each module's own scale."""

    scale: float
    std_error: float
    n_modules: int
    per_module: dict[int, float]

    def to_json(self) -> dict:
        return {"measured": self.scale, "std_error": self.std_error, "modules": self.n_modules}

    def describe(self) -> str:
        return (
            f"depth scale from the pads' pitch: {self.scale:.4f} +- {self.std_error:.4f} "
            f"({self.n_modules} modules)"
        )


def estimate_metric_scale(model: SkinModel, layout: SkinLayout) -> MetricScale | None:
    """The capture's scale from the measured taxels of ``model`` (positions in any frame,
    metres) against ``layout``'s pad patterns; None with fewer than ``MIN_MODULES`` modules of
    ``MIN_PADS`` measured taxels."""
    by_id = layout.by_id()
    measured = (model.sources == "measured") & ~model.thermal
    per_module = {}
    for module in np.unique(model.module_ids[measured]):
        sensor = by_id.get(int(module))
        if sensor is None or sensor.geometry is None:
            continue
        rows = np.flatnonzero(measured & (model.module_ids == module))
        if len(rows) < MIN_PADS:
            continue
        pattern = placed_offsets(sensor.geometry.offsets_m, 0.0, sensor.mirror)[model.pads[rows]]
        per_module[int(module)] = bent_pattern_scale(pattern, model.positions[rows])
    if len(per_module) < MIN_MODULES:
        return None
    scales = np.sort(np.fromiter(per_module.values(), float))
    cut = int(TRIM * len(scales))
    kept = scales[cut : len(scales) - cut]
    std_error = float(kept.std(ddof=1) / np.sqrt(len(kept)))
    return MetricScale(float(kept.mean()), std_error, len(per_module), per_module)


def _similarity(source: np.ndarray, target: np.ndarray):
    """(R (3, 3), t (3,), scale) of ``target ~ scale * R @ source + t`` (Umeyama 1991)."""
    rotation = fit_rigid(source, target).rotation
    mu_s, mu_t = source.mean(axis=0), target.mean(axis=0)
    spread = source - mu_s
    scale = float(np.sum((target - mu_t) * (spread @ rotation.T)) / np.sum(spread**2))
    return rotation, mu_t - scale * mu_s @ rotation.T, scale


def bent_pattern(pattern: np.ndarray, shape_operator: np.ndarray) -> np.ndarray:
    """(K, 3) the flat ``pattern`` (K, 2) metres, about its centroid, laid without stretching
    on the surface ``z = u^T S u / 2`` (``shape_operator`` S (2, 2), 1/m): the exponential
    map to third order, ``u - (u^T S u) S u / 6`` in the plane and ``u^T S u / 2`` along z
    (on a cylinder: ``sin(k x) / k`` and ``(1 - cos(k x)) / k``)."""
    u = pattern - pattern.mean(axis=0)
    Su = u @ shape_operator.T
    quad = np.einsum("ij,ij->i", u, Su)
    return np.c_[u - quad[:, None] * Su / 6.0, quad / 2.0]


def bent_pattern_scale(pattern: np.ndarray, measured: np.ndarray) -> float:
    """How many times larger the measured pads ``measured`` (K, 3) metres are than their
    ``pattern`` (K, 2) metres bent as the measured module is (``bent_pattern``); K >= 4."""
    u = pattern - pattern.mean(axis=0)
    template = np.c_[u, np.zeros(len(u))]
    design = np.c_[u[:, 0] ** 2 / 2, u[:, 0] * u[:, 1], u[:, 1] ** 2 / 2, np.ones(len(u))]
    for _ in range(BENDING_ROUNDS):
        R, t, scale = _similarity(template, measured)
        height = ((measured - t) @ R / scale)[:, 2]  # measured, in the pattern's frame
        a, b, c, _ = np.linalg.lstsq(design, height, rcond=None)[0]
        template = bent_pattern(u, np.array([[a, b], [b, c]]))
    return _similarity(template, measured)[2]


# how a calibration treats the capture's depth scale: corrected by the pads' pitch when it is
# clearly off ("auto"), always ("pitch"), or never ("given": as intrinsic.json says)
DEPTH_SCALE_CHOICES = ("auto", "pitch", "given")
# the pitch's own accuracy: the reading follows a depth error (twin, left upper leg from its
# layout, seeds 740000-740002: depth +-1 % read +1.00 / -0.99 % from the exact captures'
# reading on average), but the exact captures themselves read 1.0012-1.0036 (errors in
# 2D centring and registration shared by every module of a view); a reading within this of
# 1 is not evidence enough to rescale the skin
PITCH_ACCURACY = 0.004


def depth_correction(estimate: MetricScale | None, choice: str = "auto") -> float:
    """The factor (1: none) to scale the fused skin by, about its camera, for the depth scale
    ``estimate`` measured: ``1 / estimate.scale`` with ``choice`` "pitch", or with "auto" when
    the estimate is off by more than ``PITCH_ACCURACY`` plus two standard errors."""
    if estimate is None or choice == "given":
        return 1.0
    if choice == "pitch":
        return 1.0 / estimate.scale
    clearly_off = abs(estimate.scale - 1.0) > PITCH_ACCURACY + 2.0 * estimate.std_error
    return 1.0 / estimate.scale if clearly_off else 1.0
