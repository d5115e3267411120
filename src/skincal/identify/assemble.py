"""The calibrated skin: identified pads as a ``SkinModel`` in the link frame.

Each identified module is a rigid template placed on its pads (one link of the piecewise-rigid
sheet) plus a quadratic height field through its measured pads, because a module's flexible
board follows the curved shell: a pad it did not see is filled from that surface
(``layout-fill``), and every pad's normal is the surface's normal there, smoother than the
per-pad depth planes. Measured pads keep their measured position (``measured``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.identify.identify import Identification
from skincal.model.builders import module_pad_rows
from skincal.model.layout import SkinLayout
from skincal.model.module_geometry import PADS_PER_MODULE
from skincal.model.skin_model import ModulePlacement, SkinModel

MEASURED, FILLED = "measured", "layout-fill"
MAX_FILL_HEIGHT_M = 2.5e-3  # a module's corner stands at most this off its plane (40 mm radius)
FILL_SEARCH_M = 4e-3
FILL_LATERAL_M = 1.5e-3
FILL_AGREE_M = 1.0e-3


def _height_field(xy: np.ndarray, z: np.ndarray, template_xy: np.ndarray):
    """Coefficients of z(x, y) through the measured pads: quadratic when >= 7 pads spread over
    the module as widely as its own pads do (else its extrapolation to the far corners is
    noise), a plane with >= 3, else flat."""
    x, y = xy[:, 0], xy[:, 1]
    spread = np.linalg.eigvalsh(np.cov(xy.T))[0] if len(z) >= 3 else 0.0
    full = np.linalg.eigvalsh(np.cov(template_xy.T))[0]
    if len(z) >= 7 and spread >= 0.6 * full:
        A = np.c_[np.ones_like(x), x, y, x * x, x * y, y * y]
    elif len(z) >= 3:
        A = np.c_[np.ones_like(x), x, y]
    else:
        return np.zeros(6)
    coefficients = np.linalg.lstsq(A, z, rcond=None)[0]
    return np.r_[coefficients, np.zeros(6 - len(coefficients))]


def _surface(c: np.ndarray, xy: np.ndarray):
    """Heights (K,) and unit normals (K, 3) of the height field ``c`` at ``xy`` (K, 2)."""
    x, y = xy[:, 0], xy[:, 1]
    z = c[0] + c[1] * x + c[2] * y + c[3] * x * x + c[4] * x * y + c[5] * y * y
    dz_dx = c[1] + 2 * c[3] * x + c[4] * y
    dz_dy = c[2] + c[4] * x + 2 * c[5] * y
    n = np.c_[-dz_dx, -dz_dy, np.ones_like(x)]
    return z, n / np.linalg.norm(n, axis=1, keepdims=True)


def _fill_heights_from_depth(
    heights: np.ndarray,
    seen: np.ndarray,
    offsets: np.ndarray,
    T_ref_module: np.ndarray,
    surface_tree,
    surface_ref: np.ndarray,
) -> None:
    """Set ``heights`` (12,) metres, in place, of the pads not ``seen`` to the observed depth
    ``surface_ref`` (P, 3) under them, where enough of it agrees with the height field."""
    for j in np.flatnonzero(~seen):
        # the depth under the pad: surface points near its position on the plane
        guess = T_ref_module[:3, :3] @ np.r_[offsets[j], heights[j]] + T_ref_module[:3, 3]
        near = surface_tree.query_ball_point(guess, FILL_SEARCH_M)
        if len(near) >= 5:
            under = (surface_ref[near] - T_ref_module[:3, 3]) @ T_ref_module[:3, :3]
            lateral = np.linalg.norm(under[:, :2] - offsets[j], axis=1) < FILL_LATERAL_M
            if lateral.sum() >= 5:
                z = float(np.median(under[lateral, 2]))
                # another surface (an edge, a neighbouring link) is not this pad's
                if abs(z - heights[j]) < FILL_AGREE_M:
                    heights[j] = z


def _module_pads_ref(
    geometry,
    T_ref_module: np.ndarray,
    local: np.ndarray,
    seen: np.ndarray,
    surface_tree,
    surface_ref: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Every pad of one module in the reference frame: positions (12, 3) metres (measured
    ones from ``local`` (S, 3), module frame; the others filled) and unit normals (12, 3)."""
    offsets = geometry.offsets_m
    field = _height_field(local[:, :2], local[:, 2], offsets[geometry.taxel_pads])
    heights, local_normals = _surface(field, offsets)
    heights = np.clip(heights, -MAX_FILL_HEIGHT_M, MAX_FILL_HEIGHT_M)
    if surface_tree is not None:
        _fill_heights_from_depth(heights, seen, offsets, T_ref_module, surface_tree, surface_ref)
    positions_local = np.c_[offsets, heights]
    positions_local[seen] = local
    positions_ref = positions_local @ T_ref_module[:3, :3].T + T_ref_module[:3, 3]
    normals_ref = local_normals @ T_ref_module[:3, :3].T
    return positions_ref, normals_ref


def _empty_model(frame: str, layout: SkinLayout) -> SkinModel:
    """A model with no taxel (no module identified)."""
    empty = np.zeros(0)
    return SkinModel(
        frame,
        empty.astype(int),
        empty.astype(int),
        empty.astype(int),
        np.zeros((0, 3)),
        np.zeros((0, 3)),
        empty.astype(bool),
        empty.astype(str),
        {},
        (),
        layout.name,
        empty.astype(int),
        empty,
    )


def _model_from_columns(
    columns: dict[str, list[np.ndarray]], placements: dict, frame: str, layout: SkinLayout
) -> SkinModel:
    """The per-module columns concatenated into one model, rows sorted by taxel id."""
    cat = {k: np.concatenate(v) for k, v in columns.items()}
    order = np.argsort(cat["ids"], kind="stable")
    return SkinModel(
        frame=frame,
        taxel_ids=cat["ids"][order],
        module_ids=cat["modules"][order],
        pads=cat["pads"][order],
        positions=cat["p"][order],
        normals=cat["n"][order],
        thermal=cat["thermal"][order],
        sources=cat["src"][order],
        placements=placements,
        part=layout.name,
        n_views=cat["views"][order],
        std_m=cat["std"][order],
    )


@dataclass(frozen=True)
class MeasuredPads:
    """The fused pads a model is assembled from, row for row: ``points_ref`` (N, 3) in the
    reference frame, metres; ``n_views`` (N,) int views that measured each; ``std_m`` (N,)
    the spread of those views' points, metres (NaN: one view)."""

    points_ref: np.ndarray
    n_views: np.ndarray
    std_m: np.ndarray


def calibrated_model(
    identification: Identification,
    pads: MeasuredPads,
    layout: SkinLayout,
    T_link_ref: np.ndarray,
    frame: str,
    fill: bool = True,
    surface_ref: np.ndarray | None = None,
) -> SkinModel:
    """Identified modules of ``identification`` in the link frame.

    ``pads`` the fused pads the identification labelled; ``fill`` places the pads of
    identified modules that were not measured: on the observed depth ``surface_ref`` (P, 3)
    under the pad when there is some, else on the module's height field, never more than
    ``MAX_FILL_HEIGHT_M`` off the module's plane."""
    from scipy.spatial import cKDTree

    points_ref, n_views, std_m = pads.points_ref, pads.n_views, pads.std_m
    surface_tree = cKDTree(surface_ref) if surface_ref is not None and len(surface_ref) else None
    by_id = layout.by_id()
    R, t = T_link_ref[:3, :3], T_link_ref[:3, 3]
    columns = {
        k: [] for k in ("ids", "modules", "pads", "p", "n", "thermal", "src", "views", "std")
    }
    placements = {}
    for identity in identification.identities:
        module = identity.module_id
        if module < 0 or module not in by_id:
            continue
        geometry = by_id[module].geometry
        T_ref_module = identification.T_ref_module(identity.index)
        pad_of = identification.pad_of(identity.index)
        seen = pad_of >= 0
        local = (points_ref[pad_of[seen]] - T_ref_module[:3, 3]) @ T_ref_module[:3, :3]
        positions_ref, normals_ref = _module_pads_ref(
            geometry, T_ref_module, local, seen, surface_tree, surface_ref
        )
        pad_ids, pads, thermal = module_pad_rows(module, geometry)
        keep = seen | fill
        views = np.zeros(PADS_PER_MODULE, int)
        views[seen] = n_views[pad_of[seen]]
        spread = np.full(PADS_PER_MODULE, np.nan)
        spread[seen] = std_m[pad_of[seen]]
        columns["ids"].append(pad_ids[keep])
        columns["modules"].append(np.full(int(keep.sum()), module))
        columns["pads"].append(pads[keep])
        columns["p"].append(positions_ref[keep] @ R.T + t)
        columns["n"].append(normals_ref[keep] @ R.T)
        columns["thermal"].append(thermal[keep])
        columns["src"].append(np.where(seen, MEASURED, FILLED)[keep])
        columns["views"].append(views[keep])
        columns["std"].append(spread[keep])
        placements[module] = ModulePlacement(
            module,
            T_link_ref @ T_ref_module,
            identity.method,
            identity.confidence,
            identification.modules[identity.index].rms_m * 1e3,
            0,
        )
    if not placements:
        return _empty_model(frame, layout)
    return _model_from_columns(columns, placements, frame, layout)
