"""Second stage of the cascade: a look at each candidate's neighbourhood.

A 16 px window sees little more than one pad, so green clutter, textures and module corners
that look like a pad up close pass the dense pass. The verifier sees
``CONTEXT_PITCHES`` pad pitches around a candidate, resampled to 16 x 16 so that the
pitch is the same at every distance: a real taxel sits in a lattice of pads and traces. It is
a network of the thesis's family (same input size), run on the candidates only, so it costs
milliseconds.
"""

from __future__ import annotations

import numpy as np

from skincal.detect.networks import WINDOW

CONTEXT_PITCHES = 2.5


def context_cutouts(
    color: np.ndarray, uv: np.ndarray, pitch_px: float, pitches: float = CONTEXT_PITCHES
) -> tuple[np.ndarray, np.ndarray]:
    """Windows ``pitches * pitch_px`` pixels wide centred on ``uv`` (N, 2) float pixels,
    resampled to (16, 16): ((M, 16, 16, 3) uint8 RGB, (N,) bool which candidates got one,
    False past the image border)."""
    import cv2

    side = pitches * pitch_px
    n = int(np.ceil(side))
    half = n / 2.0
    h, w = color.shape[:2]
    uv = np.asarray(uv, float).reshape(-1, 2)
    inside = (
        (uv[:, 0] - half >= 0)
        & (uv[:, 1] - half >= 0)
        & (uv[:, 0] + half <= w - 1)
        & (uv[:, 1] + half <= h - 1)
    )
    patches = [
        cv2.resize(
            cv2.getRectSubPix(color, (n, n), (float(u), float(v))),
            (WINDOW, WINDOW),
            interpolation=cv2.INTER_AREA,
        )
        for u, v in uv[inside]
    ]
    stacked = np.array(patches, np.uint8).reshape(len(patches), WINDOW, WINDOW, 3)
    return stacked, inside


def verifier_scores(
    network, color: np.ndarray, uv: np.ndarray, pitch_px: float, pitches: float = CONTEXT_PITCHES
) -> np.ndarray:
    """(N,) taxel probability of each candidate's neighbourhood; NaN past the border."""
    import torch

    patches, inside = context_cutouts(color, uv, pitch_px, pitches)
    out = np.full(len(inside), np.nan)
    if len(patches):
        x = torch.from_numpy(patches.transpose(0, 3, 1, 2).copy()).float()
        with torch.no_grad():
            out[inside] = torch.sigmoid(network(x)[:, 0]).numpy()
    return out
