"""The skin as rendered: each module a thin PCB triangle draped on the shell.

Every module's outline (shrunk to leave the gap between modules) is subdivided and its vertices
are moved to the closest point of the shell plus the PCB thickness along the shell's normal, so
the flexible PCB follows the shell. Each vertex keeps its flat pad-offset coordinates, which the
renderer interpolates to draw pads and traces. Pad centres are draped the same way: that is
where the ground truth says the taxels are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.model.module_geometry import PadKind
from skincal.model.skin_model import SkinModel

PCB_THICKNESS_M = 0.6e-3
GAP_M = 0.5e-3  # each outline shrinks by this, so modules show the shell between them
SUBDIVISIONS = 10


@dataclass
class SkinSheet:
    """``vertices`` (V, 3) link frame; ``faces`` (F, 3); ``uv`` (V, 2) flat module coordinates
    (metres, pad-offset frame); ``face_module`` (F,) module id of each face; per module:
    ``pad_uv`` (12, 2), ``pad_kind``, ``pad_radius_m``. ``truth_positions`` (P, 3) and
    ``truth_normals`` (P, 3) are the draped pad centres, rows matching ``model``."""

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


def _drape(points: np.ndarray, scene) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on the shell and its outward normals there."""
    import open3d as o3d

    answer = scene.compute_closest_points(o3d.core.Tensor(points.astype(np.float32)))
    closest = answer["points"].numpy().astype(float)
    normals = answer["primitive_normals"].numpy().astype(float)
    return closest, normals


def build_skin_sheet(
    model: SkinModel, layout, shell, rng: np.random.Generator, module_rgb: dict | None = None
) -> SkinSheet:
    """Drape every module of ``model`` on ``shell`` (a trimesh with outward face normals)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(shell.vertices, dtype=np.float32)),
        o3d.core.Tensor(np.asarray(shell.faces, dtype=np.uint32)),
    )
    weights, grid_faces = _triangle_grid(SUBDIVISIONS)
    by_id = layout.by_id()
    vertices, faces, uvs, face_module = [], [], [], []
    pad_uv, pad_thermal, pad_radius, rgb = {}, {}, {}, {}
    from skincal.synth.styles import skin_green

    for module in model.modules:
        module = int(module)
        geometry = by_id[module].geometry
        T = model.placements[module].T_frame_module
        outline = geometry.outline_gui * geometry.gui_unit_m
        centroid = outline.mean(axis=0)
        # shrink towards the centroid so the outline moves in by GAP_M
        edge, to_centroid = outline[1] - outline[0], centroid - outline[0]
        inradius = abs(edge[0] * to_centroid[1] - edge[1] * to_centroid[0]) / np.linalg.norm(edge)
        outline = centroid + (outline - centroid) * (1 - GAP_M / inradius)
        uv = weights @ outline
        flat = np.c_[uv, np.zeros(len(uv))] @ T[:3, :3].T + T[:3, 3]
        closest, normals = _drape(flat, scene)
        # keep the shell's side facing like the module's normal
        sign = np.where(np.einsum("ij,j->i", normals, T[:3, 2]) < 0, -1.0, 1.0)[:, None]
        draped = closest + sign * normals * PCB_THICKNESS_M
        faces.append(grid_faces + sum(len(v) for v in vertices))
        vertices.append(draped)
        uvs.append(uv)
        face_module.append(np.full(len(grid_faces), module))
        pad_uv[module] = geometry.offsets_m.copy()
        pad_thermal[module] = np.array([k is PadKind.THERMAL for k in geometry.kinds])
        pad_radius[module] = geometry.radii_gui * geometry.gui_unit_m
        rgb[module] = (module_rgb or {}).get(module, skin_green(rng))
    # truth: draped pad centres, in the model's row order
    rows_T = np.array([model.placements[int(m)].T_frame_module for m in model.module_ids])
    offsets = np.array(
        [pad_uv[int(m)][p] for m, p in zip(model.module_ids, model.pads, strict=True)]
    )
    flat_pads = np.einsum("nij,nj->ni", rows_T[:, :3, :2], offsets) + rows_T[:, :3, 3]
    closest, normals = _drape(flat_pads, scene)
    sign = np.where(np.einsum("ij,ij->i", normals, rows_T[:, :3, 2]) < 0, -1.0, 1.0)[:, None]
    normals = normals * sign
    return SkinSheet(
        vertices=np.vstack(vertices),
        faces=np.vstack(faces),
        uv=np.vstack(uvs),
        face_module=np.concatenate(face_module),
        pad_uv=pad_uv,
        pad_thermal=pad_thermal,
        pad_radius_m=pad_radius,
        truth_positions=closest + normals * PCB_THICKNESS_M,
        truth_normals=normals / np.linalg.norm(normals, axis=1, keepdims=True),
        rgb=rgb,
    )
