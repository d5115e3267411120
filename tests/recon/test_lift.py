"""Lifting on depth images with known answers: planes at known poses, with holes and outliers."""

import numpy as np

from skincal.capture.types import CameraIntrinsics
from skincal.recon.lift import lift_detections

K = CameraIntrinsics.from_fov(640, 480, 69.0)


def plane_depth(normal, point, intrinsics=K):
    """Depth (H, W) of the plane through ``point`` with ``normal`` (camera frame)."""
    rays = intrinsics.pixel_rays()
    t = (point @ normal) / (rays @ normal)
    return (rays[..., 2] * t).astype(np.float32)


def test_points_and_normals_of_a_tilted_plane():
    normal = np.array([0.3, -0.2, -1.0])
    normal /= np.linalg.norm(normal)
    depth = plane_depth(normal, np.array([0.0, 0.0, 0.4]))
    rng = np.random.default_rng(0)
    uv = rng.uniform([100, 100], [540, 380], size=(50, 2))
    lifted = lift_detections(uv, depth, K)
    assert len(lifted) == 50
    # on the plane, on the pixel's ray, with the plane's normal towards the camera
    assert np.abs((lifted.points - [0, 0, 0.4]) @ normal).max() < 1e-6
    rays = np.c_[(uv[:, 0] - K.cx) / K.fx, (uv[:, 1] - K.cy) / K.fy, np.ones(50)]
    along = rays * (lifted.points[:, 2:] / rays[:, 2:])
    assert np.abs(along - lifted.points).max() < 1e-6
    assert np.allclose(lifted.normals, normal, atol=1e-6)


def test_noise_holes_and_flying_pixels_are_rejected():
    normal = np.array([0.0, 0.0, -1.0])
    clean = plane_depth(normal, np.array([0.0, 0.0, 0.45]))
    rng = np.random.default_rng(1)
    depth = clean + rng.normal(scale=1e-3, size=clean.shape).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = 0.0  # holes
    flying = rng.random(depth.shape) < 0.05
    depth[flying] = 0.3  # pixels of another surface
    uv = rng.uniform([60, 60], [580, 420], size=(40, 2))
    lifted = lift_detections(uv, depth, K)
    assert len(lifted) == 40
    assert np.median(np.abs(lifted.points[:, 2] - 0.45)) < 0.3e-3
    assert np.abs(lifted.points[:, 2] - 0.45).max() < 1.0e-3
    assert (lifted.sigma_m > 0).all() and (lifted.sigma_m < 1e-3).all()


def test_no_depth_lifts_nothing_with_the_right_shapes():
    depth = np.zeros((480, 640), np.float32)
    lifted = lift_detections(np.array([[320.0, 240.0]]), depth, K)
    assert len(lifted) == 0 and lifted.points.shape == (0, 3) and lifted.uv.shape == (0, 2)
    assert len(lift_detections(np.zeros((0, 2)), depth, K)) == 0
