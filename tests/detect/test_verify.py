"""The verifier's neighbourhood windows: scale-normalised, centred, border-aware."""

import cv2
import numpy as np

from skincal.detect.networks import build_network
from skincal.detect.verify import context_cutouts, verifier_scores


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
