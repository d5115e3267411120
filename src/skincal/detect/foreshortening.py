"""How a round pad is squashed into an ellipse where the skin is seen obliquely, from depth.

A disc of radius R lying on the surface at a point P (camera frame, metres) with unit normal
N projects, to first order, onto the ellipse ``{x : x^T C^-1 x = 1}`` about its centre's
pixel, with ``C = (f R / z)^2 Q`` and ``Q = J (I - N N^T) J^T``, ``J = [[1, 0, -X/Z], [0, 1,
-Y/Z]]``: the disc's two radii ``a, b`` (orthonormal, normal to N) map through the
projection's Jacobian, and ``a a^T + b b^T = I - N N^T``. Facing the camera on its axis, Q is
the identity; at an incidence of theta one axis shrinks by cos(theta). On the twin's parts
(cylinders seen from the side) 40 % of the visible pads lie beyond 45 degrees, where the
circles the geometry stage looked for miss them.

The shape maps here are ``(H, W, 3)`` float32 ``(q11, q12, q22)`` of Q at every pixel, the
identity off the skin; ``None`` everywhere means circles.
"""

from __future__ import annotations

import numpy as np

# The surface's normal is taken from the depth smoothed over this many pad radii: sensor
# noise makes the depth's pixel-to-pixel slope meaningless, and skin bends over centimetres
NORMAL_SMOOTHING_RADII = 1.0
# Flatter than this (cos of the incidence) is read as this: an ellipse thinner than a fifth
# of its length has no inside to sample
MIN_SQUASH = 0.2


def shape_from_depth(
    depth: np.ndarray, fx: float, skin: np.ndarray, radius_px: float
) -> np.ndarray:
    """(H, W, 3) float32: Q (module docstring) at each pixel of ``depth`` (H, W) metres, from
    its normal (the depth over ``skin`` (H, W) bool smoothed by ``NORMAL_SMOOTHING_RADII``
    times ``radius_px``, the typical pad radius in pixels); the principal point taken at the
    image's centre and the pixels square (the normal barely depends on them). The identity
    off ``skin``."""
    import cv2

    h, w = depth.shape
    shape = np.zeros((h, w, 3), np.float32)
    shape[..., 0] = shape[..., 2] = 1.0
    if not skin.any():
        return shape
    sigma = max(1.0, NORMAL_SMOOTHING_RADII * radius_px)
    weight = cv2.GaussianBlur(skin.astype(np.float32), (0, 0), sigma)
    z = cv2.GaussianBlur(np.where(skin, depth, 0.0).astype(np.float32), (0, 0), sigma)
    z = z / np.maximum(weight, 1e-6)
    z_u = cv2.Sobel(z, cv2.CV_32F, 1, 0, ksize=3)[skin] / 8.0
    z_v = cv2.Sobel(z, cv2.CV_32F, 0, 1, ksize=3)[skin] / 8.0
    rows, cols = np.nonzero(skin)
    z = z[skin].astype(np.float64)
    x = (cols - (w - 1) / 2) / fx
    y = (rows - (h - 1) / 2) / fx
    # the surface's tangents along the columns and rows (P = z (x, y, 1)), and their cross
    # product, the normal
    tu = (z / fx + x * z_u, y * z_u, z_u)
    tv = (x * z_v, z / fx + y * z_v, z_v)
    n = np.stack(
        [
            tu[1] * tv[2] - tu[2] * tv[1],
            tu[2] * tv[0] - tu[0] * tv[2],
            tu[0] * tv[1] - tu[1] * tv[0],
        ]
    )
    n /= np.maximum(np.linalg.norm(n, axis=0), 1e-12)
    # Q = J (I - n n^T) J^T, J's rows (1, 0, -x) and (0, 1, -y)
    along_u, along_v = n[0] - x * n[2], n[1] - y * n[2]
    q = np.stack([1 + x * x - along_u**2, x * y - along_u * along_v, 1 + y * y - along_v**2], 1)
    shape[skin] = _floored(q)
    return shape


def _floored(q: np.ndarray) -> np.ndarray:
    """(N, 3): the 2 x 2 matrices ``q`` (N, 3) with their smaller eigenvalue raised to
    ``MIN_SQUASH`` squared of their larger one."""
    a, b, d = q.T
    half_trace = (a + d) / 2
    spread = np.sqrt(np.maximum(half_trace**2 - (a * d - b * b), 0.0))
    large, small = half_trace + spread, half_trace - spread
    floor = MIN_SQUASH**2 * large
    thin = small < floor
    # Q = small I + (large - small) e e^T: the larger axis kept, the smaller raised
    gain = (large - floor) / np.maximum(large - small, 1e-12)
    raised = np.stack([floor + gain * (a - small), gain * b, floor + gain * (d - small)], axis=1)
    return np.where(thin[:, None], raised, q)


def shape_at(shape: np.ndarray | None, uv: np.ndarray) -> np.ndarray:
    """(N, 3) float64: the shape map ``shape`` (H, W, 3) at the nearest pixel of each of
    ``uv`` (N, 2) pixels; the identity where ``shape`` is None."""
    uv = np.asarray(uv, float).reshape(-1, 2)
    if shape is None:
        return np.tile([1.0, 0.0, 1.0], (len(uv), 1))
    h, w = shape.shape[:2]
    u = np.clip(np.round(uv[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.round(uv[:, 1]).astype(int), 0, h - 1)
    return shape[v, u].astype(float)


def ellipse_points(q: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """(N, K, 2): the points ``unit`` (K, 2) of the unit circle (or scaled: rings) mapped
    onto each ellipse ``q`` (N, 3), by Q's square root: a ring of radius rho around a pad
    becomes the ellipse the pad's ring of radius rho projects to."""
    a, b, d = q[:, 0], q[:, 1], q[:, 2]
    root_det = np.sqrt(np.maximum(a * d - b * b, 0.0))
    trace = np.sqrt(np.maximum(a + d + 2 * root_det, 1e-12))
    s11, s12, s22 = (a + root_det) / trace, b / trace, (d + root_det) / trace
    x, y = unit[None, :, 0], unit[None, :, 1]
    return np.stack([s11[:, None] * x + s12[:, None] * y, s12[:, None] * x + s22[:, None] * y], -1)


def centre_offsets(q: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(N, 2): from an edge point of an ellipse ``q`` (N, 3) (unit major radius) with unit
    gradient ``normals`` (N, 2), the step to the ellipse's centre along either side: ``Q n /
    sqrt(n^T Q n)`` (``n`` itself for a circle)."""
    a, b, d = q[:, 0], q[:, 1], q[:, 2]
    nx, ny = normals[:, 0], normals[:, 1]
    qx, qy = a * nx + b * ny, b * nx + d * ny
    length = np.sqrt(np.maximum(nx * qx + ny * qy, 1e-12))
    return np.stack([qx / length, qy / length], axis=1)


def perimeter_share(shape: np.ndarray) -> np.ndarray:
    """(H, W) float32: each pixel's ellipse's perimeter over its major radius's circle's,
    about ``(sqrt(l1) + sqrt(l2)) / 2`` of Q's eigenvalues: the votes a squashed pad's
    outline can give."""
    a, b, d = shape[..., 0], shape[..., 1], shape[..., 2]
    half_trace = (a + d) / 2
    spread = np.sqrt(np.maximum(half_trace**2 - (a * d - b * b), 0.0))
    large, small = half_trace + spread, np.maximum(half_trace - spread, 0.0)
    return ((np.sqrt(large) + np.sqrt(small)) / 2).astype(np.float32)
