"""Round pads seen obliquely: the ellipse a pad projects to, from depth (detect.foreshortening),
and pads found as those ellipses."""

import numpy as np
import pytest

from drawn_pads import PATTERN, drawn_skin, matched
from skincal.detect.foreshortening import (
    centre_offsets,
    ellipse_points,
    perimeter_share,
    shape_from_depth,
)
from skincal.detect.pattern import find_pads, rectified_lengths


def plane_depth(normal, distance_m, fx, shape=(240, 320)):
    """(H, W) metres: the depth of the plane ``normal . P = distance_m`` (camera frame), the
    principal point at the image's centre."""
    h, w = shape
    x = (np.arange(w) - (w - 1) / 2) / fx
    y = (np.arange(h) - (h - 1) / 2) / fx
    ray_dot_normal = normal[0] * x[None, :] + normal[1] * y[:, None] + normal[2]
    return distance_m / ray_dot_normal


def axes(q):
    """The ellipse's semi-axes (small, large) and the small one's direction."""
    values, vectors = np.linalg.eigh(np.array([[q[0], q[1]], [q[1], q[2]]]))
    return np.sqrt(values), vectors[:, 0]


@pytest.mark.parametrize("tilt_deg", [0.0, 40.0, 60.0])
def test_a_plane_seen_at_an_angle_squashes_its_pads_by_the_cosine(tilt_deg):
    # a plane turned about the image's columns: pads shortened along the rows (v) by cos
    tilt = np.radians(tilt_deg)
    normal = np.array([0.0, -np.sin(tilt), -np.cos(tilt)])
    depth = plane_depth(normal, -0.4 * np.cos(tilt), fx=600.0)
    shape = shape_from_depth(depth, 600.0, np.ones(depth.shape, bool), radius_px=3.0)
    (small, large), direction = axes(shape[120, 160])
    assert small / large == pytest.approx(np.cos(tilt), abs=0.02)
    assert large == pytest.approx(1.0, abs=0.02)
    if tilt_deg:
        assert abs(direction[1]) > 0.99  # the short axis along the tilt


def test_ellipse_maps_and_their_centres_agree():
    # a disc's outline mapped onto the ellipse Q: every outline point's gradient leads back
    # to the centre through centre_offsets
    q = np.array([[0.8, 0.25, 0.5]])
    angles = np.linspace(0, 2 * np.pi, 36, endpoint=False)
    outline = ellipse_points(q, np.c_[np.cos(angles), np.sin(angles)])[0]  # (36, 2)
    a, b, d = q[0]
    inverse = np.linalg.inv([[a, b], [b, d]])
    gradient = outline @ inverse  # the implicit function's gradient, x^T Q^-1 x = 1
    gradient /= np.linalg.norm(gradient, axis=1, keepdims=True)
    steps = centre_offsets(np.repeat(q, 36, axis=0), gradient)
    assert np.allclose(steps, outline, atol=1e-9)
    # the circle: a step of one radius along the gradient, all of the circumference
    circle = np.array([[1.0, 0.0, 1.0]])
    assert np.allclose(centre_offsets(circle, np.array([[0.6, 0.8]])), [[0.6, 0.8]])
    assert perimeter_share(circle.reshape(1, 1, 3))[0, 0] == pytest.approx(1.0)


def test_lattice_distances_rectified_as_facing_the_camera():
    q = np.array([[1.0, 0.0, 0.25]] * 3)  # squashed to a half along v
    uv = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 5.0]])
    pairs = np.array([[0, 1], [0, 2]])
    assert np.allclose(rectified_lengths(uv, pairs, q), [10.0, 10.0])
    assert np.allclose(rectified_lengths(uv, pairs), [10.0, 5.0])


@pytest.mark.parametrize("look", ["darker", "lighter"])
def test_pads_seen_at_63_degrees_are_found_as_ellipses(look):
    # drawn lattices squashed to 0.45 along the rows: circles of the pad's radius miss them;
    # with the squash known, they are found and centred
    pitch_px = 24.0
    image, centres, radius = drawn_skin(look, pitch_px, seed=21 + len(look), squash=0.45)
    radius_map = np.full(image.shape[:2], radius, np.float32)
    squash = np.zeros((*image.shape[:2], 3), np.float32)
    squash[..., 0], squash[..., 2] = 1.0, 0.45**2
    found = find_pads(image, PATTERN, radius_map=radius_map, squash=squash)
    recall, precision, error = matched(found.uv, centres, pitch_px)
    assert recall >= 0.9 and precision >= 0.95 and error < 0.7, (recall, precision, error)
