"""Pads from geometry alone (``detect.pattern``): drawn lattices of pads in several looks,
on backgrounds of random hues with clutter, are recovered at their known centres."""

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from skincal.detect.pattern import PadPattern, find_pads, lattice_triangles
from skincal.errors import SkincalError
from skincal.model.module_geometry import TRIANGLE_10PAD

PATTERN = PadPattern(TRIANGLE_10PAD.pitch_m, TRIANGLE_10PAD.taxel_radius_m)


def hex_lattice(pitch_px, origin, rows, cols, angle_deg):
    """(N, 2) pixel centres of a triangular lattice, turned by ``angle_deg``."""
    a = np.radians(angle_deg)
    e1 = pitch_px * np.array([np.cos(a), np.sin(a)])
    e2 = pitch_px * np.array([np.cos(a + np.pi / 3), np.sin(a + np.pi / 3)])
    return np.array(
        [origin + i * e1 + j * e2 - (j // 2) * e1 for j in range(rows) for i in range(cols)]
    )


def drawn_skin(look, pitch_px, seed, shape=(300, 320)):
    """An RGB image with a lattice of pads of ``look`` and clutter; and the pad centres."""
    rng = np.random.default_rng(seed)
    board = rng.integers(0, 256, 3)
    image = np.empty((*shape, 3), np.uint8)
    image[:] = rng.integers(0, 256, 3)  # the background: some other hue
    centres = hex_lattice(pitch_px, np.array([60.0, 50.0]), 5, 6, rng.uniform(-20, 20))
    x0, y0 = centres.min(0) - pitch_px * 0.7
    x1, y1 = centres.max(0) + pitch_px * 0.7
    cv2.rectangle(image, (int(x0), int(y0)), (int(x1), int(y1)), [int(c) for c in board], -1)
    radius = PATTERN.radius_pitches * pitch_px * rng.uniform(0.85, 1.15)
    darker = np.clip(board.astype(int) - 70, 0, 255)
    lighter = np.clip(board.astype(int) + 70, 0, 255)
    for u, v in centres:
        centre = (int(round(u * 16)), int(round(v * 16)))
        r = int(round(radius * 16))
        if look == "lighter":
            cv2.circle(image, centre, r, [int(c) for c in lighter], -1, cv2.LINE_AA, 4)
        elif look == "darker":
            cv2.circle(image, centre, r, [int(c) for c in darker], -1, cv2.LINE_AA, 4)
        else:  # outlined: a thin dark ring on the board's own colour
            cv2.circle(image, centre, r, [int(c) for c in darker], 1, cv2.LINE_AA, 4)
    # clutter beside the skin: bright lines and a few lone discs of the pads' size
    for _ in range(4):
        p, q = rng.integers(0, [shape[1], shape[0]], (2, 2))
        p[1], q[1] = rng.integers(int(y1) + 4, shape[0], 2)
        cv2.line(image, tuple(int(c) for c in p), tuple(int(c) for c in q), (240, 240, 240), 2)
    for u in rng.uniform(10, shape[1] - 10, 3):
        cv2.circle(image, (int(u), int(y1 + 2 * pitch_px)), int(radius), (20, 20, 20), -1)
    noisy = image.astype(float) + rng.normal(0, 3, image.shape)
    image = cv2.GaussianBlur(np.clip(noisy, 0, 255).astype(np.uint8), (0, 0), 0.7)
    return image, centres, radius


def matched(found_uv, centres, pitch_px):
    """(recall, precision, median error px) at a third of a pitch."""
    if not len(found_uv):
        return 0.0, 0.0, np.inf
    distance, _ = cKDTree(found_uv).query(centres)
    back, _ = cKDTree(centres).query(found_uv)
    near = distance < pitch_px / 3
    return near.mean(), (back < pitch_px / 3).mean(), float(np.median(distance[near]))


@pytest.mark.parametrize("look", ["lighter", "darker", "outlined"])
@pytest.mark.parametrize("pitch_px", [16.0, 30.0])
def test_pads_of_any_look_found_with_the_size_given(look, pitch_px):
    image, centres, radius = drawn_skin(look, pitch_px, seed=int(pitch_px) + len(look))
    found = find_pads(image, PATTERN, radius_px=radius)
    recall, precision, error = matched(found.uv, centres, pitch_px)
    assert recall >= 0.95 and precision >= 0.95, (recall, precision)
    assert error < 1.0


@pytest.mark.parametrize("look", ["lighter", "outlined"])
def test_pad_size_searched_without_a_hint(look):
    pitch_px = 24.0
    image, centres, radius = drawn_skin(look, pitch_px, seed=7)
    found = find_pads(image, PATTERN)
    recall, precision, _ = matched(found.uv, centres, pitch_px)
    assert recall >= 0.9 and precision >= 0.95, (recall, precision, found.radius_px)
    assert abs(found.pitch_px - pitch_px) < 0.15 * pitch_px


def test_nothing_found_is_empty_arrays():
    rng = np.random.default_rng(3)
    image = np.clip(128 + rng.normal(0, 3, (120, 160, 3)), 0, 255).astype(np.uint8)
    found = find_pads(image, PATTERN, radius_px=5.0)
    assert found.uv.shape == (0, 2) and found.likeness.shape == (0,)


def test_scattered_points_close_no_lattice_triangle():
    # three mutual neighbours one pitch apart: one triangle; a point far away: none
    uv = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 8.66], [60.0, 60.0]])
    assert list(lattice_triangles(uv, 10.0)) == [1, 1, 1, 0]
    # a line of points one pitch apart closes no triangle
    assert lattice_triangles(np.c_[np.arange(6) * 10.0, np.zeros(6)], 10.0).sum() == 0


def test_bad_arguments_are_named():
    with pytest.raises(SkincalError, match="radius"):
        PadPattern(6e-3, 7e-3)
    with pytest.raises(SkincalError, match="colour"):
        find_pads(np.zeros((10, 10), np.uint8), PATTERN)
