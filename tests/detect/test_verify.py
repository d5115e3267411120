"""The verifier's neighbourhood windows: scale-normalised, centred, border-aware."""

import cv2
import numpy as np
import torch

from skincal.detect.networks import OFFSET_SCALE, build_network
from skincal.detect.verify import (
    CONTEXT_PITCHES,
    MAX_OFFSET_PITCHES,
    context_cutouts,
    refine_candidates,
    verifier_outputs,
    verifier_scores,
)


def lattice_image(pitch: float, centre=(200.0, 150.0)) -> np.ndarray:
    """Bright discs on a square lattice of ``pitch`` px around ``centre``, dark between."""
    image = np.full((300, 400, 3), 20, np.uint8)
    for i in range(-3, 4):
        for j in range(-3, 4):
            c = (int(round(centre[0] + i * pitch)), int(round(centre[1] + j * pitch)))
            cv2.circle(image, c, max(1, int(pitch / 4)), (200, 200, 200), -1)
    return image


def test_windows_look_the_same_at_every_pitch():
    # the same lattice at 10 and 20 px pitch gives nearly the same 16 x 16 window
    small, inside_s = context_cutouts(lattice_image(10.0), [[200.0, 150.0]], 10.0, pitches=2.0)
    large, inside_l = context_cutouts(lattice_image(20.0), [[200.0, 150.0]], 20.0, pitches=2.0)
    assert inside_s.all() and inside_l.all() and small.shape == (1, 16, 16, 3)
    a, b = small[0].astype(float), large[0].astype(float)
    assert np.abs(a - b).mean() < 25
    # the centre pad is in the middle, the corners between pads are dark
    assert a[7:9, 7:9].mean() > 120 and b[7:9, 7:9].mean() > 120
    assert b[3:5, 3:5].mean() < 60


def test_border_candidates_get_no_window_and_nan_scores():
    image = lattice_image(12.0)
    uv = np.array([[200.0, 150.0], [5.0, 150.0], [200.0, 296.0]])
    patches, inside = context_cutouts(image, uv, 12.0)
    assert inside.tolist() == [True, False, False] and len(patches) == 1
    scores = verifier_scores(build_network("cnn4"), image, uv, 12.0)
    assert np.isfinite(scores[0]) and 0 <= scores[0] <= 1 and np.isnan(scores[1:]).all()
    empty, none_inside = context_cutouts(image, np.zeros((0, 2)), 12.0)
    assert empty.shape == (0, 16, 16, 3) and none_inside.shape == (0,)
    assert verifier_scores(build_network("cnn4"), image, np.zeros((0, 2)), 12.0).shape == (0,)


class BrightCentroid(torch.nn.Module):
    """A stand-in verifier that knows the answer: taxel logit +5, and the offset from the
    window's centre to the centroid of its bright pixels, in pad pitches x OFFSET_SCALE
    (the window spans CONTEXT_PITCHES pitches in 16 px)."""

    def forward(self, x):
        bright = (x.mean(dim=1) > 100).float()  # (B, 16, 16)
        yy, xx = torch.meshgrid(torch.arange(16.0), torch.arange(16.0), indexing="ij")
        total = bright.sum(dim=(1, 2)).clamp(min=1)
        du = (bright * xx).sum(dim=(1, 2)) / total - 7.5
        dv = (bright * yy).sum(dim=(1, 2)) / total - 7.5
        scale = CONTEXT_PITCHES / 16 * OFFSET_SCALE
        return torch.stack(
            [torch.full_like(du, 5.0), torch.zeros_like(du), du * scale, dv * scale], 1
        )


def test_refinement_moves_candidates_onto_the_pad_and_scores_them_there():
    # one bright disc at a known sub-pixel centre; candidates 4 px off in several directions
    pitch, centre = 12.0, np.array([200.3, 150.6])
    image = np.full((300, 400, 3), 20, np.uint8)
    cv2.circle(image, (int(centre[0] * 16), int(centre[1] * 16)), 3 * 16, (220,) * 3, -1, shift=4)
    angles = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    uv = centre + 4.0 * np.c_[np.cos(angles), np.sin(angles)]
    moved, score = refine_candidates(BrightCentroid(), image, uv, pitch, steps=2)
    assert np.linalg.norm(moved - centre, axis=1).max() < 0.6
    assert np.allclose(score, 1 / (1 + np.exp(-5.0)))
    # a move is capped at MAX_OFFSET_PITCHES: a candidate 1.1 pitches off moves that far only
    far = centre + [[1.1 * pitch, 0.0]]
    step, _ = refine_candidates(BrightCentroid(), image, far, pitch, steps=1)
    assert np.isclose(far[0, 0] - step[0, 0], MAX_OFFSET_PITCHES * pitch)


def test_a_verifier_without_offsets_leaves_candidates_where_they_are():
    image = lattice_image(12.0)
    uv = np.array([[200.0, 150.0], [5.0, 150.0]])
    network = build_network("cnn4").eval()
    score, offset = verifier_outputs(network, image, uv, 12.0)
    assert np.isnan(offset).all() and np.isfinite(score[0]) and np.isnan(score[1])
    moved, second = refine_candidates(network, image, uv, 12.0)
    assert np.array_equal(moved, uv) and np.allclose(second, score, equal_nan=True)
    empty, nothing = refine_candidates(BrightCentroid(), image, np.zeros((0, 2)), 12.0)
    assert empty.shape == (0, 2) and nothing.shape == (0,)
