"""Mirroring a skin part to the other body side.

The left part's 3D arrangement is the mirror image of the right part's (reflection through the
robot's sagittal plane), but its module ids and orientations come from its own ``.ini``: the
two layouts are paired by matching the target layout onto the source layout (a reflection or
rotation plus translation, found by exhaustive hypotheses), then each target module takes its
twin's mirrored centre and normal, and its in-plane angle is resolved from its own layout.
Modules without a twin are reported and not placed.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from skincal.errors import ModelError
from skincal.model.builders import model_from_module_frames
from skincal.model.findings import Finding, Severity
from skincal.model.layout import SkinLayout
from skincal.model.placement import neighbour_radius
from skincal.model.skin_model import SkinModel

TWIN_TOLERANCE = 0.25  # x neighbour spacing: how far a twin may sit from its mirrored place


@dataclass(frozen=True)
class LayoutPairing:
    """``twins``: target module id -> source module id; ``T_source_target`` (3, 3) 2D
    homogeneous map of target layout points onto the source layout; ``reflected`` whether it
    is a reflection; ``unpaired_target`` / ``unpaired_source``: ids without a twin."""

    twins: dict[int, int]
    T_source_target: np.ndarray
    reflected: bool
    rms_gui: float
    unpaired_target: tuple[int, ...]
    unpaired_source: tuple[int, ...]


def _linear_maps() -> list[tuple[np.ndarray, bool]]:
    """Candidate linear parts: rotations by k*60 deg and reflections about axes at k*30 deg."""
    maps = []
    for k in range(6):
        a = np.radians(60 * k)
        maps.append((np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]), False))
        b = np.radians(30 * k) * 2  # reflection about the axis at angle 30k: [[cos2t, sin2t],..]
        maps.append((np.array([[np.cos(b), np.sin(b)], [np.sin(b), -np.cos(b)]]), True))
    return maps


def pair_layouts(
    source: SkinLayout, target: SkinLayout, prefer_reflection: bool = True
) -> LayoutPairing:
    """Pair modules of ``target`` with those of ``source`` by the best rigid/reflected fit."""
    source_ids = source.module_ids
    target_ids = target.module_ids
    S = source.centres_gui()
    P = target.centres_gui()
    if not len(S) or not len(P):
        raise ModelError("cannot pair empty layouts", path=target.path)
    tolerance = TWIN_TOLERANCE * neighbour_radius(S)
    tree = cKDTree(S)
    best = None
    for A, reflected in _linear_maps():
        if not prefer_reflection and reflected:
            continue
        mapped = P @ A.T
        # Every pairing of one target module with one source module proposes a translation.
        translations = (S[None, :, :] - mapped[:, None, :]).reshape(-1, 2)
        candidates = mapped[None, :, :] + translations[:, None, :]
        distances, _ = tree.query(candidates.reshape(-1, 2))
        distances = distances.reshape(len(translations), len(P))
        inliers = distances <= tolerance
        counts = inliers.sum(axis=1)
        score = counts - np.where(inliers, distances, 0).sum(axis=1) / (tolerance * len(P) + 1)
        k = int(np.argmax(score))
        key = (score[k], reflected == prefer_reflection)
        if best is None or key > best[0]:
            best = (key, A, reflected, translations[k])
    _, A, reflected, t = best
    # Refine the translation on the inliers, then pair one-to-one (mutual nearest).
    mapped = P @ A.T + t
    d, j = tree.query(mapped)
    inl = d <= tolerance
    if inl.any():
        t = t + (S[j[inl]] - mapped[inl]).mean(axis=0)
        mapped = P @ A.T + t
        d, j = tree.query(mapped)
    reverse = cKDTree(mapped)
    twins = {}
    for i in range(len(P)):
        if d[i] <= tolerance and reverse.query(S[j[i]])[1] == i:
            twins[int(target_ids[i])] = int(source_ids[j[i]])
    rms = (
        float(np.sqrt(np.mean(d[[target_ids.tolist().index(k) for k in twins]] ** 2)))
        if twins
        else float("nan")
    )
    T = np.eye(3)
    T[:2, :2] = A
    T[:2, 2] = t
    return LayoutPairing(
        twins=twins,
        T_source_target=T,
        reflected=reflected,
        rms_gui=rms,
        unpaired_target=tuple(int(m) for m in target_ids if int(m) not in twins),
        unpaired_source=tuple(int(m) for m in source_ids if int(m) not in set(twins.values())),
    )


def sagittal_mirror(robot, source_link: str, target_link: str, plane_normal_root=(0.0, 1.0, 0.0)):
    """``M_target_source`` (4, 4), det -1: reflects points of ``source_link``'s frame through the
    robot's sagittal plane (normal ``plane_normal_root`` in the root frame, through its origin)
    into ``target_link``'s frame, at the zero joint configuration."""
    n = np.asarray(plane_normal_root, dtype=float)
    n = n / np.linalg.norm(n)
    S = np.eye(4)
    S[:3, :3] -= 2.0 * np.outer(n, n)
    return np.linalg.inv(robot.T_root_link(target_link)) @ S @ robot.T_root_link(source_link)


def mirror_module_frame(M_target_source: np.ndarray, T_source_module: np.ndarray) -> np.ndarray:
    """The mirror image of a module frame as a right-handed frame with z still outward."""
    R = M_target_source[:3, :3]
    T = np.eye(4)
    T[:3, 3] = M_target_source[:3, :3] @ T_source_module[:3, 3] + M_target_source[:3, 3]
    T[:3, 0] = R @ T_source_module[:3, 0]
    T[:3, 2] = R @ T_source_module[:3, 2]
    T[:3, 1] = np.cross(T[:3, 2], T[:3, 0])
    return T


def mirror_model(
    source_model: SkinModel,
    source_layout: SkinLayout,
    target_layout: SkinLayout,
    M_target_source: np.ndarray,
    target_frame: str,
) -> SkinModel:
    """The target side's model from the source side's 3D model and the target's layout."""
    pairing = pair_layouts(source_layout, target_layout)
    frames = {}
    for target_id, source_id in pairing.twins.items():
        placement = source_model.placements.get(source_id)
        if placement is not None:
            frames[target_id] = mirror_module_frame(M_target_source, placement.T_frame_module)
    findings = []
    if pairing.unpaired_target:
        findings.append(
            Finding(
                Severity.WARNING,
                "no-mirror-twin",
                f"{len(pairing.unpaired_target)} module(s) of {target_layout.path.name} sit where "
                f"{source_layout.path.name} has no module: placed differently on the two sides, "
                "not placed",
                pairing.unpaired_target,
                str(target_layout.path),
            )
        )
    if pairing.unpaired_source:
        findings.append(
            Finding(
                Severity.INFO,
                "no-mirror-twin",
                f"{len(pairing.unpaired_source)} module(s) of {source_layout.path.name} have "
                f"no twin in {target_layout.path.name}",
                pairing.unpaired_source,
                str(source_layout.path),
            )
        )
    model = model_from_module_frames(
        target_layout, frames, target_frame, source=f"mirror of {source_model.frame}"
    )
    # Missing frames are exactly the unpaired modules, already reported above.
    kept = [
        f
        for f in model.findings
        if not (
            f.check == "module-sets-differ" and set(f.triangles) <= set(pairing.unpaired_target)
        )
    ]
    return replace(model, findings=tuple(kept) + tuple(findings))
