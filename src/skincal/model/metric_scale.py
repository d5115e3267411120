"""Metric self-calibration: the pads' pitch is fixed by the PCB, so the size of every measured
module against its pad pattern tells how much too long or short the capture's depth is.

A depth ``(1 + e)`` times too long lifts every point ``(1 + e)`` times too far from its
camera, and the registered views agree on it: the fused skin is the true skin scaled by
``1 + e`` (in the reference camera's frame). Each module's measured pads are fitted to its
pattern by a similarity; the scale of that fit, over the modules, estimates ``1 + e``. A
focal length error scales the image plane only, and shows up here too, in part.

The estimate assumes flat modules: a module bent over a shell is shorter chord-wise than its
pattern, so skin on small radii reads small (the demo part's cylinder: about 1 %); on the
twin's lower legs it reads 1.0017 +- 0.0012 for an exact depth and 1.0106 +- 0.0012 for one
1 % long. It is reported, not applied.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.geometry.fit import fit_scale
from skincal.model.layout import SkinLayout
from skincal.model.module_geometry import placed_offsets
from skincal.model.skin_model import SkinModel

MIN_PADS = 6  # measured taxels a module needs to weigh in (of 10)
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
        source = np.c_[pattern, np.zeros(len(rows))]
        per_module[int(module)] = fit_scale(source, model.positions[rows])
    if len(per_module) < MIN_MODULES:
        return None
    scales = np.sort(np.fromiter(per_module.values(), float))
    cut = int(TRIM * len(scales))
    kept = scales[cut : len(scales) - cut]
    std_error = float(kept.std(ddof=1) / np.sqrt(len(kept)))
    return MetricScale(float(kept.mean()), std_error, len(per_module), per_module)
