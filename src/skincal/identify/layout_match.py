"""Name the observed modules from the 2D layout alone.

The layout fixes, for every module, where its neighbours are and how they are turned relative
to it. An observed module, once given a layout id, predicts the layout position of each
observed neighbour (its offset in the module's own frame, taken into layout axes by the
module's orientation and mirror), and the neighbour takes the layout module found there if its
own pads are turned the way the layout says. Growing from a seed module over the observed
neighbourhood names every module it reaches; every layout module is tried as the seed's id and
the growth that explains the most modules wins. The runner-up says how unique the answer is
(a skin with a repeating layout seen only in part can be ambiguous: then a prior decides).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.geometry.transforms import wrap_angle
from skincal.identify.modules import ObservedModule
from skincal.model.layout import SkinLayout
from skincal.model.module_geometry import GUI_UNIT_M

NEIGHBOUR_M = 0.026  # observed modules this close are neighbours (first ring about 16 mm)
SNAP_GUI = 7.0  # a predicted layout position names the layout module within this (under
# half the spacing of neighbouring modules, about 16 GUI units)
WIDE_SNAP_SHARE = 0.5  # second pass: of the layout's module spacing (the nearest free one)
TURN_DEG = 25.0  # a neighbour's own orientation may disagree this much with the layout's
# a growth's count of modules named loses this much for each module whose own pads' turn it
# overrules, and for each module whose prior module it contradicts: another source of
# evidence says otherwise there (a layout symmetric under a half turn fits the modules
# seen both ways, and only the prior then tells them apart)
CONTRADICTED = 0.75


@dataclass(frozen=True)
class LayoutMatch:
    """Ids of observed modules from the layout.

    ``module_ids`` (M,) int layout id of every observed module (-1: not reached);
    ``variant`` (M,) int which of the module's pad labellings (0: primary, k: alternative k-1)
    the layout agrees with; ``residual_gui`` (M,) distance from the predicted layout position,
    GUI units; ``score`` modules named; ``runner_up`` modules named by the best growth that
    names a different set of ids; ``hypotheses`` ranked ``(score, ids)`` of distinct answers.
    """

    module_ids: np.ndarray
    variant: np.ndarray
    residual_gui: np.ndarray
    score: float
    runner_up: float
    hypotheses: tuple = ()

    def __bool__(self) -> bool:
        return self.score > 0

    @property
    def unique(self) -> bool:
        return self.score > self.runner_up


def _frames(module: ObservedModule) -> list[np.ndarray]:
    return [labelling.T_ref_module for labelling in module.labellings]


def _overruled(module: ObservedModule, variant: int) -> bool:
    """The layout's labelling contradicts what the module's own pads said."""
    return variant > 0 and module.labellings[variant].score < module.score - 0.5


def layout_axes(sensor) -> np.ndarray:
    """(2, 2) template axes -> layout axes (orientation after mirror)."""
    a = np.radians(sensor.orientation_deg)
    rotation = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return rotation @ np.diag([-1.0 if sensor.mirror else 1.0, 1.0])


def _angle_of(A: np.ndarray) -> float:
    return float(np.arctan2(A[1, 0], A[0, 0]))


@dataclass(frozen=True)
class _Grounds:
    """What every growth reads and none changes: the observed ``modules`` and their
    ``neighbours`` (per module, the indices of the others within ``NEIGHBOUR_M``, nearest
    first); the layout's ``sensors``, their ``centres`` (K, 2) GUI units and a KD-tree over
    them."""

    modules: list[ObservedModule]
    neighbours: list[list[int]]
    sensors: list
    centres: np.ndarray
    tree: object  # scipy.spatial.cKDTree of ``centres``


def _grow(seed, seed_variant, seed_id, grounds: _Grounds):
    n = len(grounds.modules)
    ids = np.full(n, -1)
    variant = np.zeros(n, int)
    residual = np.full(n, np.nan)
    ids[seed], variant[seed], residual[seed] = seed_id, seed_variant, 0.0
    _extend(ids, variant, residual, [seed], grounds, SNAP_GUI)
    return ids, variant, residual


def _extend(ids, variant, residual, queue, grounds: _Grounds, snap):
    """Grow the naming in place from the modules in ``queue`` (breadth first)."""
    modules, neighbours, sensors = grounds.modules, grounds.neighbours, grounds.sensors
    centres, tree = grounds.centres, grounds.tree
    used = {int(m) for m in ids if m >= 0}
    queue = list(queue)
    while queue:
        o = queue.pop(0)
        T_o = _frames(modules[o])[variant[o]]
        A_o = layout_axes(sensors[ids[o]])
        c_o = centres[ids[o]]
        for j in neighbours[o]:
            if ids[j] >= 0:
                continue
            # each labelling of the neighbour: where it puts the module in the layout, and
            # its turn against the layout's there; the nearest place with the layout's turn
            # wins (turned labellings share a centre; shifted ones a turn)
            best, best_v, best_m = (np.inf, np.inf), -1, -1
            for v, T_j in enumerate(_frames(modules[j])):
                local = (T_j[:3, 3] - T_o[:3, 3]) @ T_o[:3, :3]
                # unrolled: the tangent-plane direction with the 3D distance (a curved shell
                # shortens the projection)
                flat = local[:2] * np.linalg.norm(local) / max(np.linalg.norm(local[:2]), 1e-9)
                distance, m = tree.query(c_o + A_o @ (flat / GUI_UNIT_M))
                if distance > snap or m in used:
                    continue
                x_in_o = T_o[:3, :3].T @ T_j[:3, 0]
                observed_turn = np.arctan2(x_in_o[1], x_in_o[0])
                # mirror flags flip the sense of the turn in layout axes
                layout_turn = _angle_of(A_o.T @ layout_axes(sensors[m]))
                mismatch = abs(wrap_angle(observed_turn - layout_turn))
                if mismatch <= np.radians(TURN_DEG) and (distance, mismatch) < best:
                    best, best_v, best_m = (distance, mismatch), v, m
            if best_v < 0:
                continue
            ids[j], variant[j], residual[j] = best_m, best_v, best[0]
            used.add(best_m)
            queue.append(j)


def match_layout(
    modules: list[ObservedModule],
    layout: SkinLayout,
    seeds: int = 3,
    preferred: np.ndarray | None = None,
) -> LayoutMatch:
    """Layout ids for ``modules`` (observed, any common frame).

    ``preferred`` (M,) int ids another source (a prior) suggests, -1 where it says nothing:
    a growth loses ``CONTRADICTED`` for each module it names otherwise, and among growths
    ranked equal the one agreeing most with it wins.
    No module or no layout module: a falsy result."""
    from scipy.spatial import cKDTree

    sensors = list(layout.modules)
    n = len(modules)
    if n == 0 or not sensors:
        return LayoutMatch(np.full(n, -1), np.zeros(n, int), np.full(n, np.nan), 0, 0)
    centres = np.array([s.xy for s in sensors])
    layout_ids = np.array([s.module_id for s in sensors])
    tree = cKDTree(centres)
    points = np.array([m.centre for m in modules])
    neighbours = _neighbours(points, NEIGHBOUR_M)
    grounds = _Grounds(modules, neighbours, sensors, centres, tree)
    order = sorted(range(n), key=lambda i: (modules[i].ambiguous, -modules[i].score))
    results = {}
    for seed in order[:seeds]:
        for v in range(1 if not modules[seed].ambiguous else len(_frames(modules[seed]))):
            for k in range(len(sensors)):
                ids, variant, residual = _grow(seed, v, k, grounds)
                named = ids >= 0
                named_ids = layout_ids[np.maximum(ids, 0)]
                agree = contradicted = 0
                if preferred is not None:
                    agree = int(np.sum(named & (named_ids == preferred)))
                    contradicted = int(np.sum(named & (preferred >= 0) & (named_ids != preferred)))
                key = tuple(np.where(named, named_ids, -1))
                overruled = sum(_overruled(modules[i], variant[i]) for i in np.flatnonzero(named))
                # an answer that overrules the pads' own turn of many modules, or the prior's
                # names, is a wrong one
                doubted = CONTRADICTED * (overruled + contradicted)
                rank = (float(named.sum() - doubted), agree, -float(np.nansum(residual)))
                if key not in results or rank > results[key][0]:
                    results[key] = (rank, ids, variant, residual)
    ranked = sorted(results.values(), key=lambda r: r[0], reverse=True)
    (score, _, _), ids, variant, residual = ranked[0]
    # the drawing is not an exact unrolling everywhere: modules the growth left out get a
    # second chance with a wider snap (half the layout's module spacing), the named
    # ones staying as they are
    ids, variant, residual = ids.copy(), variant.copy(), residual.copy()
    named = list(np.flatnonzero(ids >= 0))
    spacing = layout_spacing(centres)
    wide = max(SNAP_GUI, WIDE_SNAP_SHARE * spacing)
    _extend(ids, variant, residual, named, grounds, wide)
    best_key = tuple(np.where(ids >= 0, layout_ids[np.maximum(ids, 0)], -1))
    # the runner-up: the best growth that names the modules differently
    runner_up = 0
    for rank, other, _, _ in ranked[1:]:
        key = tuple(np.where(other >= 0, layout_ids[np.maximum(other, 0)], -1))
        both = (np.array(key) >= 0) & (np.array(best_key) >= 0)
        if np.any(np.array(key)[both] != np.array(best_key)[both]):
            runner_up = rank[0]
            break
    module_ids = np.where(ids >= 0, layout_ids[np.maximum(ids, 0)], -1)
    hypotheses = tuple(
        (r[0][0], np.where(r[1] >= 0, layout_ids[np.maximum(r[1], 0)], -1)) for r in ranked[:5]
    )
    return LayoutMatch(module_ids, variant, residual, score, runner_up, hypotheses)


def _neighbours(points: np.ndarray, radius: float) -> list[list[int]]:
    """For each point, the others within ``radius``, nearest first (growth takes the
    best-determined step first)."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(points).query_ball_point(points, radius)
    return [
        sorted((j for j in p if j != i), key=lambda j, i=i: np.linalg.norm(points[j] - points[i]))
        for i, p in enumerate(pairs)
    ]


def layout_spacing(centres: np.ndarray) -> float:
    """Median nearest-neighbour distance of layout module centres, GUI units."""
    if len(centres) < 2:
        return 0.0
    d = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    return float(np.median(d.min(axis=1)))
