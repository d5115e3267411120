"""The depth scale at which views of known poses agree, on a construction with a known answer."""

import numpy as np
import pytest

from skincal.recon.depth_scale import depth_scale_from_poses

PITCH_M = 5e-3


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``T_link_cam`` (4, 4) of a camera at ``eye`` looking at ``target`` (OpenCV axes)."""
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, eye
    return T


def views_of_pads(depth_factor: float, noise_m: float = 0.0, seed: int = 0):
    """Pads on a lattice over a cylinder, seen by two cameras 0.2 m apart whose depth reads
    ``depth_factor`` times the true one."""
    rng = np.random.default_rng(seed)
    a, h = np.meshgrid(np.arange(-8, 9) * PITCH_M / 0.05, np.arange(-8, 9) * PITCH_M)
    pads = np.c_[0.05 * np.sin(a.ravel()), h.ravel(), 0.05 * np.cos(a.ravel())]
    poses = [look_at(np.array([dx, 0.0, 0.4]), np.zeros(3)) for dx in (-0.1, 0.1)]
    points_cam = []
    for T in poses:
        p = (pads - T[:3, 3]) @ T[:3, :3]
        points_cam.append(p * depth_factor + rng.normal(0, noise_m, p.shape))
    return points_cam, poses


@pytest.mark.parametrize("factor", [0.98, 0.995, 1.0, 1.01, 1.03])
def test_the_scale_that_makes_the_views_meet_is_found(factor):
    points_cam, poses = views_of_pads(factor)
    assert depth_scale_from_poses(points_cam, poses, PITCH_M) == pytest.approx(1 / factor, abs=2e-4)


def test_noise_of_a_real_depth_leaves_it_within_a_few_hundredths_of_a_percent():
    points_cam, poses = views_of_pads(1.01, noise_m=0.3e-3, seed=4)
    assert depth_scale_from_poses(points_cam, poses, PITCH_M) == pytest.approx(1 / 1.01, abs=1e-3)


def test_a_single_view_tells_nothing():
    points_cam, poses = views_of_pads(1.0)
    assert depth_scale_from_poses(points_cam[:1], poses[:1], PITCH_M) is None
