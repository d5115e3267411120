"""Refine an anchor with the link's mesh: the skin's height and tilt from the CAD surface, its
position along the surface from the prior.

A prior places the skin only as well as its frames: URDF module frames sit on the CAD surface,
about a millimetre from the skin's top, and a remounted module is off by millimetres in plane.
Over many pads the in-plane errors average out, the height error does not. The mesh fixes
exactly that: the observed surface, moved down by the skin's thickness, must lie on it
(point-to-plane rows), while the pads keep near their prior positions (point-to-point rows,
weighted less), which pins the sliding a point-to-plane fit leaves free on a near-cylinder.
Gauss-Newton on a small rigid correction, with a robust (Huber) weight on every row.
"""

from __future__ import annotations

import numpy as np

from skincal.anchor.result import AnchorResult
from skincal.geometry.transforms import make_transform

PRIOR_WEIGHT = 0.3  # a prior pad counts this much relative to one surface point per axis
HUBER_M = 1.5e-3
MAX_SURFACE_POINTS = 4000


def _skew(v: np.ndarray) -> np.ndarray:
    """(N, 3, 3) cross-product matrices of (N, 3) vectors."""
    z = np.zeros(len(v))
    return np.stack(
        [
            np.stack([z, -v[:, 2], v[:, 1]], -1),
            np.stack([v[:, 2], z, -v[:, 0]], -1),
            np.stack([-v[:, 1], v[:, 0], z], -1),
        ],
        axis=1,
    )


def _rotation(omega: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(omega).as_matrix()


def refine_on_mesh(
    anchor: AnchorResult,
    surface_ref: np.ndarray,
    surface_normals_ref: np.ndarray,
    pads_ref: np.ndarray,
    pads_prior: np.ndarray,
    mesh,
    skin_thickness_m: float,
    iterations: int = 10,
) -> AnchorResult:
    """``anchor`` refined: ``surface_ref`` (P, 3) observed skin surface with outward normals
    (P, 3); ``pads_ref`` (K, 3) identified pads and ``pads_prior`` (K, 3) their prior
    positions (link frame); ``mesh`` the link's trimesh. Returns a new ``AnchorResult``
    ('prior+mesh'), or the input unchanged with the reason in a falsy result's place when the
    surface does not lie on the mesh."""
    import open3d as o3d

    if len(surface_ref) > MAX_SURFACE_POINTS:
        pick = np.random.default_rng(0).choice(len(surface_ref), MAX_SURFACE_POINTS, replace=False)
        surface_ref, surface_normals_ref = surface_ref[pick], surface_normals_ref[pick]
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)),
    )
    shell_ref = surface_ref - skin_thickness_m * surface_normals_ref
    T = anchor.T_link_ref.copy()
    rms = np.inf
    for _ in range(iterations):
        x = shell_ref @ T[:3, :3].T + T[:3, 3]
        closest = scene.compute_closest_points(o3d.core.Tensor(x.astype(np.float32)))
        m = closest["points"].numpy().astype(float)
        n = closest["primitive_normals"].numpy().astype(float)
        r_surface = np.einsum("ij,ij->i", n, x - m)
        near = np.abs(r_surface) < 5e-3
        if near.sum() < 50:
            return AnchorResult(
                anchor.T_link_ref,
                anchor.method,
                anchor.converged,
                anchor.residual_m,
                anchor.n_points,
                anchor.reason,
            )
        x, n, r_surface = x[near], n[near], r_surface[near]
        # rows: d r = (x cross n) . omega + n . v
        J_surface = np.c_[np.cross(x, n), n]
        p = pads_ref @ T[:3, :3].T + T[:3, 3]
        r_prior = (p - pads_prior).reshape(-1)
        J_prior = np.concatenate([-_skew(p), np.broadcast_to(np.eye(3), (len(p), 3, 3))], axis=2)
        J_prior = J_prior.reshape(-1, 6)
        J = np.r_[J_surface, np.sqrt(PRIOR_WEIGHT) * J_prior]
        r = np.r_[r_surface, np.sqrt(PRIOR_WEIGHT) * r_prior]
        w = np.where(np.abs(r) < HUBER_M, 1.0, HUBER_M / np.maximum(np.abs(r), 1e-12))
        step = np.linalg.lstsq(J * w[:, None], -r * w, rcond=None)[0]
        T = make_transform(_rotation(step[:3]), step[3:]) @ T
        rms = float(np.sqrt(np.mean(r_surface**2)))
        if np.linalg.norm(step[3:]) < 1e-6 and np.linalg.norm(step[:3]) < 1e-6:
            break
    return AnchorResult(T, anchor.method + "+mesh", True, rms, int(near.sum()))
