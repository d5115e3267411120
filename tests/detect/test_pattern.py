"""Pads from geometry alone (``detect.pattern``): drawn lattices of pads in several looks,
on backgrounds of random hues with clutter, are recovered at their known centres."""

import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from drawn_pads import PATTERN, drawn_skin, matched
from skincal.detect.pattern import (
    PadEdges,
    PadPattern,
    at_triangle_centres,
    find_pads,
    lattice_triangles,
    triangle_corners,
)
from skincal.errors import SkincalError
from skincal.model.module_geometry import TRIANGLE_10PAD


@pytest.mark.parametrize("look", ["lighter", "darker", "outlined"])
@pytest.mark.parametrize("pitch_px", [16.0, 30.0])
def test_pads_of_any_look_found_with_the_size_given(look, pitch_px):
    image, centres, radius = drawn_skin(look, pitch_px, seed=int(pitch_px) + len(look))
    found = find_pads(image, PATTERN, radius_px=radius)
    recall, precision, error = matched(found.uv, centres, pitch_px)
    assert recall >= 0.95 and precision >= 0.95, (recall, precision)
    assert error < 1.0


@pytest.mark.parametrize("look", ["lighter", "darker", "outlined"])
def test_pads_seen_obliquely_are_centred_on_their_true_centres(look):
    # the skin at 50 degrees to the view: ellipses, their neighbours closer along one axis
    # (the votes' peaks lie 1-2 px off there: the rings' centres are chosen)
    image, centres, radius = drawn_skin(look, 24.0, seed=11 + len(look), squash=0.64)
    found = find_pads(image, PATTERN, radius_px=radius)
    distance = cKDTree(found.uv).query(centres)[0]
    assert (distance < 24.0 / 3).mean() >= 0.9, distance
    assert np.median(distance) < 0.5 and np.percentile(distance[distance < 8], 90) < 1.0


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


@pytest.mark.parametrize("radius", [3.0, 6.0, 12.0, 20.0])
def test_a_disc_edge_votes_once_per_pixel_of_circumference_at_any_size(radius):
    """A filled disc's edge gives its centre a share of about 1, an outlined pad's ring about
    2 (both of its edges), whatever the radius: the votes' floor means the same at any size.
    (A ring under 2 px wide is one line, its two edges merged: drawn from 10 px only.)"""
    size = int(6 * radius) | 1
    centre = size // 2
    looks = [(-1, 1.0)] + ([(int(0.15 * radius * 8), 2.0)] if radius >= 10 else [])
    for thickness, expected in looks:
        # drawn 8 times larger and averaged down, as a camera averages over its pixels
        big = np.full((size * 8, size * 8), 0.6, np.float32)
        cv2.circle(big, (centre * 8 + 4,) * 2, int(radius * 8), 0.3, thickness, cv2.LINE_AA)
        gray = cv2.resize(big, (size, size), interpolation=cv2.INTER_AREA)
        votes = PadEdges(gray).votes(radius)
        peak = votes[centre - 1 : centre + 2, centre - 1 : centre + 2].max()
        assert abs(peak - expected) < 0.35 * expected, (radius, thickness, peak)


def test_a_real_photo_shrunk_to_small_pads_keeps_its_pads():
    """upperarm_lateral (gold triangles, pads 20 px) shrunk to 11 px pads, as a farther
    camera sees it: read at its own scale the pads' thin rings fall under the noise (21 % of
    them found before the working scale); resampled to the working scale, most are found."""
    color, labels = _real_photo("upperarm_lateral")
    scale = 11.0 / 20.0
    small = cv2.resize(color, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    found = find_pads(small, WITH_TRIANGLES, radius_px=5.5)
    uv = (found.uv + 0.5) / scale - 0.5
    # the photo's unlabelled, foreshortened skin counts neither way
    boxes = np.loadtxt(LABELS / "upperarm_lateral.ignore.csv", delimiter=",", skiprows=1)

    def outside(points):
        inside = np.zeros(len(points), bool)
        for x0, y0, x1, y1 in boxes.reshape(-1, 4):
            u, v = points[:, 0], points[:, 1]
            inside |= (u >= x0) & (u < x1) & (v >= y0) & (v < y1)
        return points[~inside]

    pitch = float(np.median(cKDTree(labels).query(labels, k=2)[0][:, 1]))
    recall, precision, _ = matched(outside(uv), outside(labels), pitch)
    assert recall >= 0.8 and precision >= 0.9, (recall, precision)


def test_a_lattice_shaken_is_less_regular():
    from drawn_pads import hex_lattice
    from skincal.detect.pattern import lattice_irregularity

    lattice = hex_lattice(20.0, np.array([50.0, 50.0]), 6, 6, 10.0)
    lattice[:, 1] = 50 + 0.6 * (lattice[:, 1] - 50)  # seen obliquely: still regular
    assert lattice_irregularity(lattice, 20.0) < 1e-6
    shaken = lattice + np.random.default_rng(0).normal(0, 1.0, lattice.shape)
    assert 0.4 < lattice_irregularity(shaken, 20.0) < 1.5
    assert lattice_irregularity(lattice[:5], 20.0) == np.inf


def test_the_gap_between_three_pads_is_not_a_pad():
    # a lattice triangle one pitch wide, and a weaker point at its centre: the gap
    uv = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 8.66], [5.0, 2.9], [30.0, 0.0]])
    votes = np.array([1.0, 1.2, 0.9, 0.5, 0.4])
    corners = triangle_corners(uv, 10.0)
    assert at_triangle_centres(uv, votes, corners, 10.0).tolist() == [0, 0, 0, 1, 0]
    # ... but a point stronger than the corners is not taken for their gap
    votes[3] = 1.5
    assert not at_triangle_centres(uv, votes, corners, 10.0).any()


def test_bad_arguments_are_named():
    with pytest.raises(SkincalError, match="radius"):
        PadPattern(6e-3, 7e-3)
    with pytest.raises(SkincalError, match="color must be"):
        find_pads(np.zeros((10, 10), np.uint8), PATTERN)


LABELS = Path(__file__).resolve().parents[1] / "data" / "photos"
PHOTOS = Path(__file__).resolve().parents[3] / "shared" / "data" / "photos"
WITH_TRIANGLES = PadPattern(
    TRIANGLE_10PAD.pitch_m,
    TRIANGLE_10PAD.taxel_radius_m,
    TRIANGLE_10PAD.offsets_m[TRIANGLE_10PAD.taxel_pads] / TRIANGLE_10PAD.pitch_m,
)


def _real_photo(name):
    """A photo of ../shared/data/photos (RGB) and its labels (tests/data/photos)."""
    photo = PHOTOS / f"{name}.png"
    if not photo.is_file():
        if os.environ.get("SKINCAL_REQUIRE_DATA") == "1":
            pytest.fail(f"{photo} not found (SKINCAL_REQUIRE_DATA=1)")
        pytest.skip(f"{photo} not found")
    labels = np.loadtxt(LABELS / f"{name}.csv", delimiter=",", skiprows=1).reshape(-1, 2)
    return cv2.imread(str(photo))[:, :, ::-1].copy(), labels


def test_real_palm_photo_pads_found_where_the_network_finds_none():
    """The palm board of ../shared/data/photos (copper discs on green, a look the networks
    never saw) against its hand-checked labels (tests/data/photos/palm_board.csv)."""
    from skincal.detect.pattern_detector import pattern_detections

    color, labels = _real_photo("palm_board")
    pitch = float(np.median(cKDTree(labels).query(labels, k=2)[0][:, 1]))
    found = pattern_detections(
        color, None, None, PadPattern(TRIANGLE_10PAD.pitch_m, TRIANGLE_10PAD.taxel_radius_m), 45.0
    )
    recall, precision, _ = matched(found.uv, labels, pitch)
    assert recall >= 0.9 and precision >= 0.95, (recall, precision)
