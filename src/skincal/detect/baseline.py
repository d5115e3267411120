"""A classical baseline for the benchmark table: Laplacian-of-Gaussian blobs inside the gates."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from skincal.detect.detector import Detections
from skincal.detect.filters import RGB_THESIS, candidate_mask
from skincal.detect.peaks import find_peaks


def log_blobs(
    color: np.ndarray,
    depth: np.ndarray | None = None,
    sigma_px: float = 2.0,
    threshold: float = 4.0,
    radius_px: float = 4.0,
) -> Detections:
    """Bright discs of about ``sigma_px * sqrt(2)`` radius: -sigma^2 LoG of the green channel."""
    green = color[:, :, 1].astype(np.float32)
    response = -(sigma_px**2) * ndimage.gaussian_laplace(green, sigma_px)
    response[~candidate_mask(color, depth, RGB_THESIS, grow_px=2)] = 0
    peaks = find_peaks(response, threshold, radius_px)
    if not len(peaks):
        return Detections.empty()
    score = response[peaks[:, 1], peaks[:, 0]]
    return Detections(
        peaks.astype(float), score / max(score.max(), 1e-9), np.full(len(peaks), "taxel")
    )
