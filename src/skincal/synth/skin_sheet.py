"""The skin as rendered: each module a thin PCB triangle draped on the shell.

Every module's outline (shrunk to leave the gap between modules) is subdivided and its vertices
are moved to the closest point of the shell plus the PCB thickness along the shell's normal, so
the flexible PCB follows the shell; the draped grid is then relaxed on the shell until its
edges are as long as on the flat PCB, as a bent PCB does not stretch. Each
vertex keeps its flat pad-offset coordinates, which the renderer interpolates to draw pads and
traces. The ground truth of a pad is the point of the rendered sheet at the pad centre's
coordinates, with that triangle's normal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.model.module_geometry import PadKind
from skincal.model.skin_model import SkinModel

PCB_THICKNESS_M = 0.6e-3
GAP_M = 0.5e-3  # each outline shrinks by this, so modules show the shell between them
SUBDIVISIONS = 10
UNSTRETCH_ROUNDS = 60  # relaxation rounds (pads 6.5 mm apart then read 0.02-0.05 % short)


@dataclass
class SkinSheet:
    """``vertices`` (V, 3) link frame; ``faces`` (F, 3); ``uv`` (V, 2) flat module coordinates
    (metres, pad-offset frame); ``face_module`` (F,) module id of each face; per module:
    ``pad_uv`` (12, 2), ``pad_kind``, ``pad_radius_m``. ``truth_positions`` (P, 3) and
    ``truth_normals`` (P, 3) are the draped pad centres, rows matching ``model``;
    ``thickness_m`` the sheet's height above the shell (0: painted on its facets)."""

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    face_module: np.ndarray
    pad_uv: dict
    pad_thermal: dict
    pad_radius_m: dict
    truth_positions: np.ndarray
    truth_normals: np.ndarray
    rgb: dict
    thickness_m: float = PCB_THICKNESS_M


def _triangle_grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric grid of a triangle: (V, 3) weights and (F, 3) faces."""
    weights, index = [], {}
    for i in range(n + 1):
        for j in range(n + 1 - i):
            index[(i, j)] = len(weights)
            weights.append((i / n, j / n, 1 - (i + j) / n))
    faces = []
    for i in range(n):
        for j in range(n - i):
            faces.append((index[(i, j)], index[(i + 1, j)], index[(i, j + 1)]))
            if i + j < n - 1:
                faces.append((index[(i + 1, j)], index[(i + 1, j + 1)], index[(i, j + 1)]))
    return np.array(weights), np.array(faces)


def triangle_normals(triangles: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Unit normals (N, 3) of triangles (N, 3, 3), on the side of ``reference`` (3,).

    Draping can fold a small triangle flat onto a shell edge; a triangle without area takes
    ``reference`` itself rather than a NaN.
    """
    n = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 1e-12, n / np.maximum(length, 1e-300), reference)
    return n * np.where(n @ reference < 0, -1.0, 1.0)[:, None]


def _drape(points: np.ndarray, scene) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on the shell and its outward normals there."""
    import open3d as o3d

    answer = scene.compute_closest_points(o3d.core.Tensor(points.astype(np.float32)))
    closest = answer["points"].numpy().astype(float)
    normals = answer["primitive_normals"].numpy().astype(float)
    return closest, normals


def _shell_raycaster(shell):
    """An Open3D raycasting scene of the shell (trimesh), for closest-point queries."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(shell.vertices, dtype=np.float32)),
        o3d.core.Tensor(np.asarray(shell.faces, dtype=np.uint32)),
    )
    return scene


def _module_grid_uv(geometry, weights: np.ndarray) -> np.ndarray:
    """(V, 2) flat module coordinates (metres, pad-offset frame) of the barycentric grid
    ``weights`` (V, 3) over the module's outline, shrunk so it moves in by ``GAP_M``."""
    outline = geometry.outline_gui * geometry.gui_unit_m
    centroid = outline.mean(axis=0)
    # shrink towards the centroid so the outline moves in by GAP_M
    edge, to_centroid = outline[1] - outline[0], centroid - outline[0]
    inradius = abs(edge[0] * to_centroid[1] - edge[1] * to_centroid[0]) / np.linalg.norm(edge)
    outline = centroid + (outline - centroid) * (1 - GAP_M / inradius)
    return weights @ outline


def _drape_module(uv: np.ndarray, T: np.ndarray, scene, thickness_m: float) -> np.ndarray:
    """(V, 3) link-frame vertices: the module's flat grid ``uv`` (V, 2) placed by
    ``T_frame_module`` ``T``, moved onto the shell and ``thickness_m`` out from it."""
    flat = np.c_[uv, np.zeros(len(uv))] @ T[:3, :3].T + T[:3, 3]
    closest, normals = _drape(flat, scene)
    # keep the shell's side facing like the module's normal
    sign = np.where(np.einsum("ij,j->i", normals, T[:3, 2]) < 0, -1.0, 1.0)[:, None]
    return closest + sign * normals * thickness_m


def _drape_unstretched(uv, faces, T, scene, thickness_m: float) -> np.ndarray:
    """``_drape_module``, then relaxed on the shell until every grid edge is as long as on
    the flat PCB: a closest-point drape, and the offset out by the thickness on a convex shell,
    stretch or shrink the sheet (0.3-0.8 % on the legs), where a real flexible PCB bends
    without stretching. Each round moves every vertex by the mean of its edges' length errors
    (Jacobi, each edge's whole error at both ends: twice as fast as halves, still stable) and
    puts it back on the shell, ``thickness_m`` out."""
    edges = np.unique(
        np.sort(np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1), axis=0
    )
    rest = np.linalg.norm(uv[edges[:, 1]] - uv[edges[:, 0]], axis=1)
    degree = np.bincount(edges.ravel(), minlength=len(uv)).astype(float)[:, None]
    points = _drape_module(uv, T, scene, thickness_m)
    for _ in range(UNSTRETCH_ROUNDS):
        d = points[edges[:, 1]] - points[edges[:, 0]]
        length = np.linalg.norm(d, axis=1)
        pull = ((length - rest) / np.maximum(length, 1e-12))[:, None] * d
        move = np.zeros_like(points)
        np.add.at(move, edges[:, 0], pull)
        np.add.at(move, edges[:, 1], -pull)
        closest, normals = _drape(points + move / degree, scene)
        sign = np.where(np.einsum("ij,j->i", normals, T[:3, 2]) < 0, -1.0, 1.0)[:, None]
        points = closest + sign * normals * thickness_m
    return points


def _pads_on_sheet(
    q: np.ndarray, module_faces: np.ndarray, uv_all: np.ndarray, vertices_all: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pads at flat coordinates ``q`` (K, 2) located in the module's sheet triangles
    ``module_faces`` (F, 3): their draped points (K, 3), link frame, and those triangles
    (K, 3, 3)."""
    a, b, c = (uv_all[module_faces[:, k]] for k in range(3))
    # barycentric coordinates of every pad in every face of the module
    v0, v1 = b - a, c - a
    d = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    rel = q[:, None, :] - a[None]
    w1 = (rel[..., 0] * v1[None, :, 1] - rel[..., 1] * v1[None, :, 0]) / d[None]
    w2 = (v0[None, :, 0] * rel[..., 1] - v0[None, :, 1] * rel[..., 0]) / d[None]
    w0 = 1 - w1 - w2
    inside = np.minimum(np.minimum(w0, w1), w2)
    face = np.argmax(inside, axis=1)  # the containing face (or the nearest, at an edge)
    k = np.arange(len(q))
    tri = vertices_all[module_faces[face]]
    points = (
        w0[k, face, None] * tri[:, 0]
        + w1[k, face, None] * tri[:, 1]
        + w2[k, face, None] * tri[:, 2]
    )
    return points, tri


def _sheet_truth(model: SkinModel, pad_uv: dict, vertices_all, faces_all, uv_all, face_module_all):
    """Truth positions (P, 3) and normals (P, 3), rows matching ``model``: each pad centre on
    the sheet exactly as rendered (its uv located in the sheet's triangles, the draped
    vertices interpolated), so pixels, depth and truth agree."""
    positions = np.zeros((len(model.module_ids), 3))
    normals = np.zeros((len(model.module_ids), 3))
    for module in np.unique(model.module_ids):
        rows = np.flatnonzero(model.module_ids == module)
        module_faces = faces_all[face_module_all == module]
        q = pad_uv[int(module)][model.pads[rows]]
        positions[rows], tri = _pads_on_sheet(q, module_faces, uv_all, vertices_all)
        module_normal = model.placements[int(module)].T_frame_module[:3, 2]
        normals[rows] = triangle_normals(tri, module_normal)
    return positions, normals


def build_skin_sheet(
    model: SkinModel,
    layout,
    shell,
    rng: np.random.Generator,
    module_rgb: dict | None = None,
    thickness_m: float = PCB_THICKNESS_M,
) -> SkinSheet:
    """Drape every module of ``model`` on ``shell`` (a trimesh with outward face normals),
    ``thickness_m`` above it (0: painted on the shell's facets)."""
    scene = _shell_raycaster(shell)
    weights, grid_faces = _triangle_grid(SUBDIVISIONS)
    by_id = layout.by_id()
    vertices, faces, uvs, face_module = [], [], [], []
    pad_uv, pad_thermal, pad_radius, rgb = {}, {}, {}, {}
    from skincal.synth.styles import skin_green

    for module in model.modules:
        module = int(module)
        geometry = by_id[module].geometry
        T = model.placements[module].T_frame_module
        uv = _module_grid_uv(geometry, weights)
        draped = _drape_unstretched(uv, grid_faces, T, scene, thickness_m)
        faces.append(grid_faces + sum(len(v) for v in vertices))
        vertices.append(draped)
        uvs.append(uv)
        face_module.append(np.full(len(grid_faces), module))
        pad_uv[module] = geometry.offsets_m.copy()
        pad_thermal[module] = np.array([k is PadKind.THERMAL for k in geometry.kinds])
        pad_radius[module] = geometry.radii_gui * geometry.gui_unit_m
        # skin_green draws from rng for every module, given a colour or not (same draws)
        rgb[module] = (module_rgb or {}).get(module, skin_green(rng))
    vertices_all = np.vstack(vertices)
    faces_all = np.vstack(faces)
    uv_all = np.vstack(uvs)
    face_module_all = np.concatenate(face_module)
    positions, normals = _sheet_truth(
        model, pad_uv, vertices_all, faces_all, uv_all, face_module_all
    )
    return SkinSheet(
        vertices=vertices_all,
        faces=faces_all,
        uv=uv_all,
        face_module=face_module_all,
        pad_uv=pad_uv,
        pad_thermal=pad_thermal,
        pad_radius_m=pad_radius,
        truth_positions=positions,
        truth_normals=normals,
        rgb=rgb,
        thickness_m=thickness_m,
    )
