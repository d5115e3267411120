"""The result of one calibration: everything the stages produced, for the outputs, the
report and the benchmarks."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skincal.anchor.result import AnchorResult
from skincal.identify.identify import Identification
from skincal.model.metric_scale import MetricScale
from skincal.model.skin_model import SkinModel
from skincal.recon.alignment import DepthOffset
from skincal.recon.fuse import FusedTaxels
from skincal.recon.register import ViewRegistration


@dataclass
class Calibration:
    """Everything one calibration produced. ``model``: the calibrated taxels in the link frame;
    ``fused`` pads in the reference view's camera frame; ``detections`` per frame;
    ``timings`` seconds per stage; ``findings`` one line each."""

    model: SkinModel
    fused: FusedTaxels
    identification: Identification
    anchor: AnchorResult
    registrations: list[ViewRegistration]
    reference_view: int
    detections: list
    link: str
    timings: dict[str, float] = field(default_factory=dict)
    findings: list[str] = field(default_factory=list)
    metric_scale: MetricScale | None = None  # the capture's depth scale, from the pads' pitch
    depth_factor: float = 1.0  # the fused skin was scaled by this to correct it (1: as given)
    depth_offset: DepthOffset | None = None  # the depth's offset from the colour, pixels

    @property
    def n_taxels(self) -> int:
        return self.model.n_taxels

    def summary(self) -> str:
        measured = int(np.sum((self.model.sources == "measured") & ~self.model.thermal))
        return (
            f"{self.n_taxels} taxels ({measured} measured) in {self.identification.n_identified} "
            f"modules; anchor: {self.anchor.describe()}; "
            f"{sum(self.timings.values()):.1f} s"
        )
