"""Taxels projected back into a view: known pixels on a plane seen from a known pose; the ones
facing away, outside the image or behind a nearer surface are not seen."""

import numpy as np

from skincal.capture.types import CameraIntrinsics
from skincal.geometry.transforms import make_transform
from skincal.recon.project import visible_pixels

K = CameraIntrinsics.from_fov(640, 480, 69.0)


def _rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_pixels_of_taxels_at_known_pixels_from_a_random_pose():
    rng = np.random.default_rng(3)
    uv = rng.uniform([20, 20], [620, 460], size=(40, 2))
    z = rng.uniform(0.3, 0.6, 40)
    points_cam = np.c_[(uv[:, 0] - K.cx) / K.fx * z, (uv[:, 1] - K.cy) / K.fy * z, z]
    normals_cam = np.tile([0.0, 0.0, -1.0], (40, 1))
    T_link_cam = make_transform(_rotation(rng), rng.normal(size=3))
    points_link = points_cam @ T_link_cam[:3, :3].T + T_link_cam[:3, 3]
    normals_link = normals_cam @ T_link_cam[:3, :3].T
    found, index = visible_pixels(points_link, normals_link, T_link_cam, K)
    assert np.array_equal(index, np.arange(40))
    assert np.abs(found - uv).max() < 1e-9


def test_facing_away_outside_and_occluded_taxels_are_not_seen():
    T = np.eye(4)
    points = np.array(
        [
            [0.0, 0.0, 0.4],  # seen
            [0.01, 0.0, 0.4],  # faces away
            [0.0, 0.0, -0.4],  # behind the camera
            [1.0, 0.0, 0.4],  # outside the image
            [0.0, 0.01, 0.4],  # behind a nearer surface in the depth
        ]
    )
    normals = np.tile([0.0, 0.0, -1.0], (5, 1))
    normals[1] = [0.0, 0.0, 1.0]
    depth = np.full((480, 640), 0.4, np.float32)
    u, v = K.project(points[4:5])[0]
    depth[int(round(v)) - 2 : int(round(v)) + 3, int(round(u)) - 2 : int(round(u)) + 3] = 0.3
    found, index = visible_pixels(points, normals, T, K, depth)
    assert index.tolist() == [0]
    assert found.shape == (1, 2)
    # with no depth the occluded one is seen; nothing at all gives empty arrays
    assert visible_pixels(points, normals, T, K)[1].tolist() == [0, 4]
    empty_uv, empty_index = visible_pixels(points[[1, 2, 3]], normals[[1, 2, 3]], T, K)
    assert empty_uv.shape == (0, 2) and empty_index.shape == (0,)
