"""4x4 homogeneous transforms. ``T_a_b`` maps points from frame ``b`` into frame ``a``."""

from __future__ import annotations

import numpy as np


def make_transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Build ``T`` (4, 4) float64 from a (3, 3) rotation and a (3,) translation in metres."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(rotation, dtype=float)
    T[:3, 3] = np.asarray(translation, dtype=float)
    return T


def invert_transform(T_a_b: np.ndarray) -> np.ndarray:
    """Return ``T_b_a`` (4, 4) for a rigid ``T_a_b`` (4, 4), without a general matrix inverse."""
    R = T_a_b[:3, :3]
    t = T_a_b[:3, 3]
    return make_transform(R.T, -R.T @ t)


def scaled_frame(T_a_b: np.ndarray, factor: float) -> np.ndarray:
    """``T_a_b`` (4, 4) with frame ``a`` ``factor`` times larger about its origin (the
    translation scaled, the rotation kept): how a rigid pose reads after a similarity
    correction of frame ``a``."""
    T = np.array(T_a_b, dtype=float)
    T[:3, 3] *= factor
    return T


def apply_transform(T_a_b: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Map ``points_b`` (N, 3) into frame ``a``; returns (N, 3) float64."""
    points_b = np.asarray(points_b, dtype=float).reshape(-1, 3)
    return points_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def rotate_vectors(T_a_b: np.ndarray, vectors_b: np.ndarray) -> np.ndarray:
    """Rotate direction vectors (N, 3) from frame ``b`` into frame ``a`` (no translation)."""
    return np.asarray(vectors_b, dtype=float).reshape(-1, 3) @ T_a_b[:3, :3].T


def rotation_about_z(angle_rad: float) -> np.ndarray:
    """(3, 3) rotation by ``angle_rad`` about +z (counter-clockwise seen from +z)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_2d(angle_rad: float) -> np.ndarray:
    """(2, 2) counter-clockwise rotation by ``angle_rad``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s], [s, c]])


def wrap_angle(angle_rad: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2 * np.pi) - np.pi
