"""Pose proposals between two sets of observed modules (two views of one skin).

A module's pads fix its full frame, so one module seen in both views proposes the pose between
them; the proposals that bring the most pads of one view onto pads of the same kind in the
other win. Thermal pads sit off the taxel lattice, so a proposal shifted by a pitch or turned
with a periodic layout pairs few of them, and they count double.
"""

from __future__ import annotations

import numpy as np

from skincal.geometry.pairs import SameKindIndex
from skincal.geometry.transforms import invert_transform
from skincal.identify.modules import ObservedModule

PAIR_M = 2.0e-3


def _score(T, points_a, kind_a, index_b: SameKindIndex) -> float:
    """Pads of ``a`` paired with pads of ``b`` under ``T``; thermal pads count double."""
    rows, _ = index_b.query(points_a @ T[:3, :3].T + T[:3, 3], kind_a, PAIR_M)
    paired = rows >= 0
    return float(paired.sum() + (paired & (kind_a == "thermal")).sum())


def pose_proposals(
    modules_a: list[ObservedModule],
    points_a: np.ndarray,
    kind_a: np.ndarray,
    modules_b: list[ObservedModule],
    points_b: np.ndarray,
    kind_b: np.ndarray,
    keep: int = 3,
    seeds: int = 6,
) -> list[np.ndarray]:
    """Up to ``keep`` distinct ``T_b_a`` (4, 4), best first, from modules of view ``a`` matched
    to modules of view ``b``; none when either view has no module."""
    if not modules_a or not modules_b:
        return []
    index_b = SameKindIndex(points_b, kind_b)
    seeds_a = sorted(modules_a, key=lambda m: (m.ambiguous, -m.score))[:seeds]
    scored = []
    for module_a in seeds_a:
        T_module_a = invert_transform(module_a.T_ref_module)
        for module_b in modules_b:
            labellings = (
                module_b.labellings
                if module_b.ambiguous or module_a.ambiguous
                else (module_b.labellings[:1])
            )
            for T_b_module, _, _ in labellings:
                T = T_b_module @ T_module_a
                scored.append((_score(T, points_a, kind_a, index_b), T))
    scored.sort(key=lambda s: -s[0])
    chosen: list[np.ndarray] = []
    for _, T in scored:
        if all(np.linalg.norm(T[:3, 3] - C[:3, 3]) > 3e-3 for C in chosen):
            chosen.append(T)
        if len(chosen) == keep:
            break
    return chosen
