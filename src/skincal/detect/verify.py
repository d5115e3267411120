"""Second stage of the cascade: a look at each candidate's neighbourhood.

A 16 px window sees little more than one pad, so green clutter, textures and module corners
that look like a pad up close pass the dense pass. The verifier sees
``CONTEXT_PITCHES`` pad pitches around a candidate, resampled to 16 x 16 so that the
pitch is the same at every distance: a real taxel sits in a lattice of pads and traces. It is
a network of the thesis's family (same input size), run on the candidates only, so it costs
milliseconds.

A verifier with ``networks.VERIFIER_OUTPUTS`` also says where the nearest pad's centre is:
the dense pass's peak can sit 3-5 px off a pad whose score is fragmented (noise, an occluder's
edge), which makes it both a missed taxel and a false detection. ``refine_candidates`` moves
each candidate there and scores it where it lands.
"""

from __future__ import annotations

import numpy as np

from skincal.detect.networks import OFFSET_SCALE, WINDOW

CONTEXT_PITCHES = 2.5
# a candidate moves at most this far (pad pitches): offsets are learnt up to 0.6 pitches,
# beyond which the nearest pad may be another one
MAX_OFFSET_PITCHES = 0.6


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


def verifier_outputs(
    network, color: np.ndarray, uv: np.ndarray, pitch_px: float, pitches: float = CONTEXT_PITCHES
) -> tuple[np.ndarray, np.ndarray]:
    """(score (N,) taxel probability of each candidate's neighbourhood, offset (N, 2) pixels
    from ``uv`` (N, 2) to the nearest pad's centre); NaN past the border, and offsets NaN
    throughout for a verifier without offset outputs."""
    import torch

    patches, inside = context_cutouts(color, uv, pitch_px, pitches)
    score = np.full(len(inside), np.nan)
    offset = np.full((len(inside), 2), np.nan)
    if len(patches):
        # channels last, the cutouts' own layout: the convolutions run faster on it
        x = torch.from_numpy(patches).permute(0, 3, 1, 2).float()
        with torch.no_grad():
            logits = network(x)
        score[inside] = torch.sigmoid(logits[:, 0]).numpy()
        if logits.shape[1] > 2:
            offset[inside] = logits[:, 2:4].numpy() / OFFSET_SCALE * pitch_px
    return score, offset


def verifier_scores(
    network, color: np.ndarray, uv: np.ndarray, pitch_px: float, pitches: float = CONTEXT_PITCHES
) -> np.ndarray:
    """(N,) taxel probability of each candidate's neighbourhood; NaN past the border."""
    return verifier_outputs(network, color, uv, pitch_px, pitches)[0]


def refine_candidates(
    network,
    color: np.ndarray,
    uv: np.ndarray,
    pitch_px: float,
    steps: int = 1,
    max_pitches: float = MAX_OFFSET_PITCHES,
) -> tuple[np.ndarray, np.ndarray]:
    """Candidates ``uv`` (N, 2) pixels moved ``steps`` times by the verifier's offset (each
    move at most ``max_pitches`` pad pitches), and the verifier's score where they land:
    ((N, 2) pixels, (N,) NaN past the border). A candidate with no offset stays put."""
    uv = np.asarray(uv, float).reshape(-1, 2).copy()
    score, offset = verifier_outputs(network, color, uv, pitch_px)
    for _ in range(steps):
        if not np.isfinite(offset).any():
            break
        step = np.nan_to_num(offset)
        length = np.linalg.norm(step, axis=1, keepdims=True)
        limit = max_pitches * pitch_px
        uv += step * np.minimum(1.0, limit / np.maximum(length, 1e-9))
        score, offset = verifier_outputs(network, color, uv, pitch_px)
    return uv, score
