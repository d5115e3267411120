"""The depth's offset from the colour, on drawn scenes with a known answer: discs nearer than
a wall, drawn in the colour where they are and in the depth a known offset beside it."""

import cv2
import numpy as np
import pytest

from skincal.capture.types import Frame
from skincal.recon.alignment import depth_offset, frame_depth_offset, realigned_depth

DISCS = ((120, 90, 30), (260, 170, 45), (400, 100, 25))  # (x, y, radius) pixels


def drawn(du: int, dv: int, seed: int = 0) -> Frame:
    """Colour and depth of three discs before a wall; the depth drawn (du, dv) px off."""
    rng = np.random.default_rng(seed)
    color = np.full((240, 480, 3), 90, np.uint8)
    depth = np.full((240, 480), 0.8, np.float32)
    for x, y, r in DISCS:
        cv2.circle(color, (x, y), r, (200, 170, 60), -1)
        cv2.circle(depth, (x + du, y + dv), r, 0.45, -1)
    noisy = color.astype(float) + rng.normal(0, 4, color.shape)
    return Frame(noisy.clip(0, 255).astype(np.uint8), depth)


@pytest.mark.parametrize("du, dv", [(0, 0), (2, 0), (-1, 2), (3, -3)])
def test_the_offset_drawn_is_found(du, dv):
    found = frame_depth_offset(drawn(du, dv).color, drawn(du, dv).depth)
    assert found is not None
    assert abs(found[0] - du) < 0.3 and abs(found[1] - dv) < 0.3


def test_realigned_depth_lies_on_the_colour_again():
    frames = [drawn(2, -1, seed) for seed in range(3)]
    offset = depth_offset(frames)
    assert offset.frames == 3 and round(offset.du) == 2 and round(offset.dv) == -1
    moved = realigned_depth(frames[0].depth, offset)
    assert np.array_equal(moved[5:-5, 5:-5], drawn(0, 0).depth[5:-5, 5:-5])


def test_without_depth_edges_there_is_no_estimate():
    flat = Frame(np.full((240, 480, 3), 90, np.uint8), np.full((240, 480), 0.8, np.float32))
    assert frame_depth_offset(flat.color, flat.depth) is None
    assert depth_offset([flat]) is None
