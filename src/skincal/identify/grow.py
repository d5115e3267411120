"""Place the layout's modules next to identified ones, to claim pads the module finder could
not group (a module cut by the view's edge, or grouped around the wrong centre).

An identified module and the layout say where each layout neighbour's pads must lie in the
module's tangent plane (unrolled: directions in the plane, 3D distances); fused pads found
there (same kind, within ``MATCH_M``) become that neighbour's pads, if a thermal pad is among
them or the prediction fits within ``TIGHT_M`` (the taxels form a lattice, so a prediction off
by a pitch would find taxels too). This is
the piecewise-rigid sheet: each module rigid, placed from its neighbour through the layout,
refitted on its pads.
"""

from __future__ import annotations

import numpy as np

from skincal.geometry.fit import fit_rigid
from skincal.identify.layout_match import layout_axes, layout_spacing
from skincal.identify.modules import Labelling, ObservedModule
from skincal.model.layout import SkinLayout
from skincal.model.module_geometry import GUI_UNIT_M, PadKind

MATCH_M = 2.0e-3
TIGHT_M = 1.0e-3  # a prediction this close needs no thermal pad to be trusted (a lattice
# shift would leave it off by several millimetres)
MIN_PADS = 3
REACH_M = 0.05


def _unrolled(T_module: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(K, 2) unrolled tangent coordinates of ``points`` around a module frame, metres."""
    local = (points - T_module[:3, 3]) @ T_module[:3, :3]
    planar = np.linalg.norm(local[:, :2], axis=1)
    scale = np.linalg.norm(local, axis=1) / np.maximum(planar, 1e-9)
    return local[:, :2] * scale[:, None]


def grow_from_layout(
    points: np.ndarray,
    kind: np.ndarray,
    layout: SkinLayout,
    placed: dict[int, Labelling],
    owner: np.ndarray,
    tight_m: float = TIGHT_M,
):
    """Module id -> ``ObservedModule`` (labelled as the layout says) of the modules added around
    ``placed`` (module id -> its ``Labelling``); ``owner`` (N,) bool: pads taken already;
    ``tight_m``: the mean misfit under which a prediction is trusted without a thermal pad."""
    from scipy.spatial import cKDTree

    by_id = layout.by_id()
    tree = cKDTree(points)
    taken = owner.copy()
    placed = dict(placed)
    added: dict[int, ObservedModule] = {}
    centres = {m: s.xy for m, s in by_id.items()}
    spacing = layout_spacing(np.array(list(centres.values())))
    changed = True
    while changed:
        changed = False
        for m, sensor in by_id.items():
            if m in placed or sensor.geometry is None:
                continue
            near = [o for o in placed if np.linalg.norm(centres[o] - centres[m]) < 1.45 * spacing]
            if not near:
                continue
            o = min(near, key=lambda k: np.linalg.norm(centres[k] - centres[m]))
            T_o = placed[o].T_ref_module
            A_o = layout_axes(by_id[o])
            geometry = sensor.geometry
            # the neighbour's pads in o's template axes, metres
            pads_layout = sensor.pads_gui() - by_id[o].xy
            predicted = (pads_layout @ A_o) * GUI_UNIT_M  # A_o orthogonal: A_o^T applied
            candidates = np.array(tree.query_ball_point(T_o[:3, 3], REACH_M))
            candidates = candidates[~taken[candidates]] if len(candidates) else candidates
            if len(candidates) < MIN_PADS:
                continue
            flat = _unrolled(T_o, points[candidates])
            pad_of = np.full(geometry.n_pads, -1)
            misfit = np.full(geometry.n_pads, np.nan)
            for j in range(geometry.n_pads):
                want = "thermal" if geometry.kinds[j] is PadKind.THERMAL else "taxel"
                d = np.linalg.norm(flat - predicted[j], axis=1)
                d[kind[candidates] != want] = np.inf
                d[np.isin(candidates, pad_of)] = np.inf
                k = int(np.argmin(d))
                if d[k] < MATCH_M:
                    pad_of[j] = candidates[k]
                    misfit[j] = d[k]
            taxel_pads = np.array([k is PadKind.TAXEL for k in geometry.kinds])
            if (pad_of[taxel_pads] >= 0).sum() < MIN_PADS:
                continue
            # a prediction off by a pitch would still find taxels (they form a lattice), never
            # the thermal pads, which sit off it: without one the labels are not to be trusted
            has_thermal = (~taxel_pads).any()
            tight = float(np.nanmean(misfit)) < tight_m
            if has_thermal and (pad_of[~taxel_pads] < 0).all() and not tight:
                continue
            seen = pad_of >= 0
            local = np.c_[geometry.offsets_m, np.zeros(geometry.n_pads)]
            fit = fit_rigid(local[seen], points[pad_of[seen]])
            T = fit.transform
            if T[:3, 2] @ T_o[:3, 2] < 0.5:  # turned over: not a neighbour on the same sheet
                continue
            taken[pad_of[seen]] = True
            score = float((pad_of[taxel_pads] >= 0).sum())
            placed[m] = Labelling(T, pad_of, score)
            added[m] = ObservedModule(
                T,
                pad_of,
                score,
                int((pad_of[taxel_pads] >= 0).sum()),
                int((pad_of[~taxel_pads] >= 0).sum()),
                fit.rms,
            )
            changed = True
    return added
