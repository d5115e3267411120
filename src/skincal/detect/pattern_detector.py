"""The geometry stage (``detect.pattern``) with a detector's call shape: pads sized by a
user's hint, by the depth and the focal length, or by a search, returned as ``Detections``."""

from __future__ import annotations

import numpy as np


def pattern_detections(color, depth, fx, pattern, pad_px: float | None = None):
    """``Detections`` from geometry alone (``detect.pattern.find_pads``): the pad radius in
    pixels from ``pad_px`` (a pad's diameter given by the user), else from the depth and
    focal length, else searched over ``PHOTO_RADIUS_RANGE_PX``; with the module's thermal pads
    in ``pattern``, those the placed modules tell (``detect.module_fit.thermal_pads``)."""
    from skincal.detect.detector import Detections
    from skincal.detect.filters import depth_gate
    from skincal.detect.pattern import find_pads

    radius_px = None
    radius_map = squash = None
    if pad_px is not None:
        radius_px = pad_px / 2
    elif depth is not None and fx is not None and np.any(depth > 0):
        from skincal.detect.foreshortening import shape_from_depth

        # the skin is the nearest strong surface; there, a pad's radius in pixels is known,
        # and how obliquely it is seen
        skin = depth_gate(depth)
        radius_map = np.where(skin, fx * pattern.radius_m / np.where(skin, depth, 1.0), 0.0)
        squash = shape_from_depth(depth, fx, skin, float(np.median(radius_map[skin])))
    found = find_pads(color, pattern, radius_px, radius_map=radius_map, squash=squash)
    taxels = Detections(
        found.uv, np.clip(found.likeness, 0.0, 1.0), np.full(len(found.uv), "taxel", dtype="<U7")
    )
    if pattern.module_thermal is None or pattern.module_pads is None or not len(found):
        return taxels
    from skincal.detect.module_fit import thermal_pads

    thermal_radius = found.radius_px * pattern.thermal_radius_m / pattern.radius_m
    thermal = thermal_pads(
        color, found, pattern.module_pads, pattern.module_thermal, thermal_radius
    )
    return Detections(
        np.vstack([taxels.uv, thermal]),
        np.r_[taxels.score, np.ones(len(thermal))],
        np.r_[taxels.kind, np.full(len(thermal), "thermal", dtype="<U7")],
    )


class PatternDetector:
    """The geometry stage with a detector's call shape (``detect(color, depth, fx)``), for
    ``calibrate``: pads of ``pattern`` sized by ``pad_px``, the depth, or a search."""

    def __init__(self, pattern, pad_px: float | None = None):
        self.pattern = pattern
        self.pad_px = pad_px

    def detect(self, color, depth=None, fx=None):
        return pattern_detections(color, depth, fx, self.pattern, self.pad_px)
