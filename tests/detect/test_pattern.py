"""Pads from geometry alone (``detect.pattern``): drawn lattices of pads in several looks,
on backgrounds of random hues with clutter, are recovered at their known centres."""

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from drawn_pads import PATTERN, drawn_skin, matched
from skincal.detect.pattern import PadPattern, find_pads, lattice_triangles
from skincal.errors import SkincalError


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
    with pytest.raises(SkincalError, match="color must be"):
        find_pads(np.zeros((10, 10), np.uint8), PATTERN)


def test_real_palm_photo_pads_found_where_the_network_finds_none():
    """The palm board of ../shared/data/photos (copper discs on green, a look the networks
    never saw) against its hand-checked labels (tests/data/photos/palm_board.csv)."""
    import os
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    photo = repo.parent / "shared" / "data" / "photos" / "palm_board.png"
    if not photo.is_file():
        if os.environ.get("SKINCAL_REQUIRE_DATA") == "1":
            pytest.fail(f"{photo} not found (SKINCAL_REQUIRE_DATA=1)")
        pytest.skip(f"{photo} not found")
    from skincal.detect.pattern_detector import pattern_detections
    from skincal.model.module_geometry import TRIANGLE_10PAD

    labels = np.loadtxt(
        repo / "tests" / "data" / "photos" / "palm_board.csv", delimiter=",", skiprows=1
    )
    color = cv2.imread(str(photo))[:, :, ::-1].copy()
    pitch = float(np.median(cKDTree(labels).query(labels, k=2)[0][:, 1]))
    found = pattern_detections(
        color, None, None, PadPattern(TRIANGLE_10PAD.pitch_m, TRIANGLE_10PAD.taxel_radius_m), 45.0
    )
    recall, precision, _ = matched(found.uv, labels, pitch)
    assert recall >= 0.9 and precision >= 0.95, (recall, precision)
