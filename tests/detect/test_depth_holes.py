"""The skin's depth holes filled (``detect.filters.skin_holes_filled``): a shiny board that
the depth camera misses becomes skin at the depth around it; the room and a gap at the
skin's edge stay out."""

import cv2
import numpy as np

from skincal.detect.filters import depth_gate, skin_holes_filled


def _scene():
    # a tilted plane of skin 0.38-0.42 m across the middle, the room at 1.5 m around it
    h, w = 200, 300
    depth = np.full((h, w), 1.5, np.float32)
    rows, cols = np.mgrid[0:h, 0:w]
    plane = 0.38 + 0.04 * cols / w
    on_skin = (rows > 40) & (rows < 160) & (cols > 50) & (cols < 250)
    depth[on_skin] = plane[on_skin]
    # a board's triangle without depth inside the skin, and a notch at its edge open to
    # the room
    hole = np.zeros((h, w), np.uint8)
    cv2.fillPoly(hole, [np.array([[120, 70], [180, 70], [150, 122]], np.int32)], 1)
    depth[hole > 0] = 0
    notch = (rows > 40) & (rows < 100) & (cols > 225) & (cols < 250)
    depth[notch] = 1.5
    return depth, plane, hole > 0, notch


def test_a_hole_of_a_boards_size_becomes_skin_at_the_depth_around_it():
    depth, plane, hole, notch = _scene()
    skin = depth_gate(depth)
    assert not skin[hole].any()
    filled_skin, filled_depth = skin_holes_filled(depth, skin, 60.0)
    assert filled_skin[hole].all()
    assert np.abs(filled_depth[hole] - plane[hole]).max() < 0.003
    # the room, and the notch that shows the room, keep their depth and stay out
    assert not filled_skin[notch].any()
    assert not filled_skin[depth > 1.0].any()
    assert np.array_equal(filled_depth[~hole], depth[~hole])


def test_no_skin_or_no_hole_leaves_all_as_it_was():
    depth, _, _, _ = _scene()
    nothing = np.zeros_like(depth, bool)
    skin, out = skin_holes_filled(depth, nothing, 60.0)
    assert not skin.any() and out is depth
    whole = np.where(depth > 0, depth, 0.4).astype(np.float32)
    skin, out = skin_holes_filled(whole, depth_gate(whole), 60.0)
    assert np.array_equal(skin, depth_gate(whole)) and out is whole
