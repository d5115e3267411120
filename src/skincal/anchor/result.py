"""The result every anchor returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AnchorResult:
    """``T_link_ref`` (4, 4) maps the fused frame into the link frame.

    ``method`` 'prior' | 'link-mesh' | 'known poses'; ``converged`` false with ``reason`` when
    the anchor failed (the transform is then not to be used); ``residual_m`` rms of what the
    anchor fitted (pads to the prior, surface to the mesh), metres; ``n_points`` used;
    ``note`` a doubt about a converged anchor (e.g. a second pose that fits almost as well)."""

    T_link_ref: np.ndarray
    method: str
    converged: bool
    residual_m: float
    n_points: int
    reason: str = ""
    note: str = ""  # a doubt worth a finding even when the anchor converged

    def __bool__(self) -> bool:
        return self.converged

    def describe(self) -> str:
        if not self.converged:
            return f"{self.method} failed: {self.reason}"
        return f"{self.method} (rms {self.residual_m * 1e3:.2f} mm over {self.n_points} points)"
