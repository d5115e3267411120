"""Fiducial markers (ArUco) fixed on the link beside the skin, for the markers anchor.

Each marker is a flat square of side ``size_m`` tangent to the shell, 0.3 mm above it, placed
where the shell faces the cameras and no skin is within ``CLEARANCE_M``; the truth is its
centre in the link frame (what a motion-capture probe would measure).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MARKER_DICTIONARY = "DICT_4X4_50"
MARKER_SIZE_M = 0.025
CLEARANCE_M = 0.006  # from the skin's edge (pads are within 4 mm of a module's outline)
STANDOFF_M = 0.3e-3


@dataclass(frozen=True)
class Marker:
    """``marker_id`` in the dictionary; ``T_link_marker`` (4, 4): centre, x along the printed
    marker's rows (image right), y against its columns (image up, seen from outside), z
    outward; ``size_m`` side."""

    marker_id: int
    T_link_marker: np.ndarray
    size_m: float = MARKER_SIZE_M

    @property
    def centre(self) -> np.ndarray:
        return self.T_link_marker[:3, 3]

    def bitmap(self, pixels: int = 120) -> np.ndarray:
        """(P, P) uint8 black/white image of the marker (with its black border)."""
        import cv2

        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, MARKER_DICTIONARY))
        return cv2.aruco.generateImageMarker(dictionary, self.marker_id, pixels)

    def mesh(self):
        """(vertices (4, 3), faces (2, 3)) of the square in the link frame."""
        h = self.size_m / 2
        local = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
        vertices = local @ self.T_link_marker[:3, :3].T + self.T_link_marker[:3, 3]
        return vertices, np.array([[0, 1, 2], [0, 2, 3]])

    def albedo_at(self, points_link: np.ndarray, bitmap: np.ndarray) -> np.ndarray:
        """(N,) grey albedo in [0, 1] of points on the square."""
        local = (points_link - self.T_link_marker[:3, 3]) @ self.T_link_marker[:3, :3]
        p = bitmap.shape[0]
        u = np.clip(((local[:, 0] / self.size_m) + 0.5) * p, 0, p - 1).astype(int)
        v = np.clip((0.5 - (local[:, 1] / self.size_m)) * p, 0, p - 1).astype(int)
        return np.where(bitmap[v, u] > 127, 0.85, 0.04)


def _seen_from(points: np.ndarray, eye: np.ndarray, meshes) -> np.ndarray:
    """(N,) bool: the first surface on the ray from ``eye`` to each point is the point."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    for vertices, faces in meshes:
        scene.add_triangles(
            o3d.core.Tensor(np.asarray(vertices, np.float32)),
            o3d.core.Tensor(np.asarray(faces, np.uint32)),
        )
    directions = points - eye
    distance = np.linalg.norm(directions, axis=1)
    rays = np.c_[np.broadcast_to(eye, points.shape), directions / distance[:, None]]
    hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    return hit >= distance - 1.5e-3


def place_markers(
    shell,
    skin_points: np.ndarray,
    outward: np.ndarray,
    count: int,
    rng: np.random.Generator,
    size_m: float = MARKER_SIZE_M,
    centre: np.ndarray | None = None,
    occluders=(),
) -> list[Marker]:
    """Up to ``count`` markers on ``shell`` (trimesh, link frame), facing ``outward`` (3,)
    within 70 degrees, clear of ``skin_points`` (N, 3), spread apart; ids 0, 1, ..."""
    import trimesh
    from scipy.spatial import cKDTree

    points, faces = trimesh.sample.sample_surface_even(
        shell, 20000, seed=int(rng.integers(1 << 30))
    )
    normals = shell.face_normals[faces]
    skin = cKDTree(skin_points)
    clear, _ = skin.query(points)
    near_skin = clear < 0.1  # beside the skin, where the views look
    ok = (normals @ outward > np.cos(np.radians(70))) & (clear > CLEARANCE_M + size_m * 0.5)
    ok &= near_skin
    # seen from where the cameras will be (0.4 m out from the skin's centre): the CAD mesh
    # has inner walls that face outwards too
    centre = skin_points.mean(axis=0) if centre is None else centre
    meshes = [(shell.vertices, shell.faces), *occluders]
    candidates = np.flatnonzero(ok)
    if len(candidates):
        candidates = candidates[_seen_from(points[candidates], centre + 0.4 * outward, meshes)]
    # where the cameras see them best first (as one would stick them), a little shuffled
    facing = normals[candidates] @ outward + rng.uniform(0, 0.05, len(candidates))
    chosen: list[int] = []
    for index in candidates[np.argsort(-facing)]:
        if all(np.linalg.norm(points[index] - points[c]) > 1.6 * size_m for c in chosen):
            # flat enough: the shell around the square stays within 2 mm of its plane
            # (a convex shell falls away under it; no shell may rise through it)
            around = np.linalg.norm(points - points[index], axis=1) < size_m * 0.71
            around &= normals @ normals[index] > 0.5  # this side of the shell, not inner walls
            height = (points[around] - points[index]) @ normals[index]
            if height.max() < 0.9 * STANDOFF_M and height.min() > -4e-3 and around.sum() > 20:
                chosen.append(int(index))
        if len(chosen) == count:
            break
    markers = []
    for k, index in enumerate(chosen):
        z = normals[index] / np.linalg.norm(normals[index])
        helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(z, x), z
        T[:3, 3] = points[index] + STANDOFF_M * z
        markers.append(Marker(k, T, size_m))
    return markers
