"""Camera poses for a capture: views on an arc around the skin, looking at it."""

from __future__ import annotations

import numpy as np


def look_at(
    camera_link: np.ndarray, target_link: np.ndarray, up_link: np.ndarray, roll_rad: float = 0.0
) -> np.ndarray:
    """``T_link_cam`` (4, 4) of an OpenCV camera at ``camera_link`` looking at ``target_link``
    with image up (-y) towards ``up_link`` before ``roll_rad``."""
    z = target_link - camera_link
    z = z / np.linalg.norm(z)
    x = np.cross(z, up_link)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    x, y = c * x + s * y, -s * x + c * y
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, camera_link
    return T


def arc_views(
    centre: np.ndarray,
    outward: np.ndarray,
    axis: np.ndarray,
    n_views: int,
    rng: np.random.Generator,
    distance_range=(0.3, 0.5),
    span_deg: float = 90.0,
):
    """``n_views`` poses on an arc about ``axis`` through ``centre``, centred on ``outward``."""
    axis = axis / np.linalg.norm(axis)
    outward = outward - axis * (outward @ axis)
    outward /= np.linalg.norm(outward)
    side = np.cross(axis, outward)
    angles = np.zeros(1) if n_views == 1 else np.linspace(-span_deg / 2, span_deg / 2, n_views)
    poses = []
    for angle in np.radians(angles + rng.uniform(-5, 5, size=len(angles))):
        tilt = np.radians(rng.uniform(-12, 12))
        direction = np.cos(angle) * outward + np.sin(angle) * side
        direction = np.cos(tilt) * direction + np.sin(tilt) * axis
        distance = rng.uniform(*distance_range)
        target = centre + rng.normal(scale=0.01, size=3)
        poses.append(
            look_at(centre + direction * distance, target, axis, np.radians(rng.uniform(-15, 15)))
        )
    return poses
