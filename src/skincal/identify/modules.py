"""Group fused pads into modules: the module template (10 taxels + 2 thermal pads) fitted
around candidate centre pads in each one's tangent plane.

Every fused taxel is tried as the module's centre pad; the template's in-plane angle comes from
the directions to its neighbours, and the angle that explains the most pads (thermal pads count
double: they break the taxels' 3-fold symmetry) wins. Only the template itself is tried, never
its mirror image: a module is a rigid board seen from outside, and the set of pads of the
10-pad module is mirror-symmetric (about the bisector of its thermal pads), so a mirrored
hypothesis would explain every module equally well with the wrong pad labels.
Modules are then accepted greedily, best first, each pad belonging to one module. A module
whose thermal pads were not seen keeps all the angles that explain its taxels equally well
(``alternatives``): the layout or the prior decides between them later. One that also misses
some taxels keeps every other placement of the template on the taxel lattice that puts its
pads on taxels too (``lattice_placements``): seven pads without the corners fit the
triangle pointing up and pointing down, and five can fit it shifted by a pitch.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from skincal.geometry.fit import fit_rigid, fit_rigid_2d
from skincal.geometry.transforms import scaled_frame
from skincal.model.module_geometry import TRIANGLE_10PAD, ModuleGeometry, PadKind

MATCH_M = 1.6e-3  # a template pad is explained by a detection this close (pitch 6.5 mm)
MIN_TAXELS = 5  # of 10: a module needs half its taxels seen
REFINED_TURNS = 4  # placements per anchor pad refitted to their matched pads
WELL_SEEN_TAXELS = 7  # first pass: modules seen well enough to be grouped around their centre
THERMAL_WEIGHT = 2.0


class Labelling(NamedTuple):
    """One way to label a module's pads: ``T_ref_module`` (4, 4) its template frame in the
    fused frame, ``pad_of`` (12,) int the fused pad of every template pad (-1: not seen),
    ``score`` how well the detected kinds agree with it (``_labelling_score``)."""

    T_ref_module: np.ndarray
    pad_of: np.ndarray
    score: float


@dataclass(frozen=True)
class ObservedModule:
    """One module found in the fused pads.

    ``T_ref_module`` (4, 4): template frame (x = pad offsets' x axis, z = outward normal,
    origin at the template's reference point) in the fused frame; ``pad_of`` (12,) int
    fused pad index of every template pad (-1: not seen); ``alternatives``: further
    ``Labelling`` s by the template's symmetric rotations (the same taxels, turned) and, for
    a module seen without thermal pads and without all its taxels, by its other
    ``lattice_placements`` (turned or shifted on the taxel lattice); ``score`` agreement
    of the detected kinds with the labelling (thermal pads double); ``rms_m``: fit
    residual, metres.
    """

    T_ref_module: np.ndarray
    pad_of: np.ndarray
    score: float
    n_taxels: int
    n_thermal: int
    rms_m: float
    alternatives: tuple = ()

    @property
    def centre(self) -> np.ndarray:
        return self.T_ref_module[:3, 3]

    def scaled(self, factor: float) -> ObservedModule:
        """This module in its frame made ``factor`` times larger about the origin: the
        frames' origins and the residual scale, the pad labels stay."""
        return replace(
            self,
            T_ref_module=scaled_frame(self.T_ref_module, factor),
            rms_m=self.rms_m * factor,
            alternatives=tuple(
                a._replace(T_ref_module=scaled_frame(a.T_ref_module, factor))
                for a in self.alternatives
            ),
        )

    @property
    def normal(self) -> np.ndarray:
        """(3,) outward unit normal."""
        return self.T_ref_module[:3, 2]

    @property
    def labellings(self) -> list[Labelling]:
        """Primary labelling first, then the alternatives."""
        return [Labelling(self.T_ref_module, self.pad_of, self.score), *self.alternatives]

    @property
    def ambiguous(self) -> bool:
        """The detected pads do not tell the module's turn (its thermal pads were not seen)."""
        return any(other.score >= self.score - 0.5 for other in self.alternatives)


@dataclass(frozen=True)
class _FusedPads:
    """The fused pads modules are looked for in: ``points`` (N, 3) metres, ``normals`` (N, 3)
    unit, ``kind`` (N,) 'taxel' | 'thermal', and a KD-tree over ``points``."""

    points: np.ndarray
    normals: np.ndarray
    kind: np.ndarray
    tree: object  # scipy.spatial.cKDTree of ``points``


def _tangent_basis(normal: np.ndarray) -> np.ndarray:
    """(3, 3) columns e1, e2, normal: a right-handed frame with z = ``normal``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(helper, normal)
    e1 /= np.linalg.norm(e1)
    return np.c_[e1, np.cross(normal, e1), normal]


def _turned(rel: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Template offsets ``rel`` (12, 2) from the anchor pad turned by each of ``angles`` (A,)
    radians: predicted pad positions (A, 12, 2) around the anchor."""
    c, s = np.cos(angles), np.sin(angles)
    return np.stack(
        [
            c[:, None] * rel[:, 0] - s[:, None] * rel[:, 1],
            s[:, None] * rel[:, 0] + c[:, None] * rel[:, 1],
        ],
        axis=-1,
    )


def _match_score(predicted, local, local_kind, kinds_thermal):
    """Scores (A,) and matches (A, 12) of predicted pad positions (A, 12, 2) against the local
    detections ``local`` (K, >= 2) of kinds ``local_kind`` (K,)."""
    d = np.linalg.norm(predicted[:, :, None, :] - local[None, None, :, :2], axis=-1)  # (A, 12, K)
    same_kind = kinds_thermal[:, None] == (local_kind == "thermal")[None, :]
    d = np.where(same_kind[None], d, np.inf)
    nearest = d.argmin(axis=2)
    best = np.take_along_axis(d, nearest[..., None], axis=2)[..., 0]
    matched = best < MATCH_M
    weight = np.where(kinds_thermal, THERMAL_WEIGHT, 1.0)
    score = ((1.0 - (np.where(matched, best, MATCH_M) / MATCH_M) ** 2) * matched * weight).sum(1)
    return score, np.where(matched, nearest, -1)


def find_modules(
    points: np.ndarray,
    normals: np.ndarray,
    kind: np.ndarray,
    geometry: ModuleGeometry = TRIANGLE_10PAD,
) -> list[ObservedModule]:
    """Modules in fused pads ``points`` (N, 3) metres, ``normals`` (N, 3), ``kind`` (N,).

    Returns the accepted modules, best first; none found: an empty list."""
    from scipy.spatial import cKDTree

    points = np.asarray(points, float)
    kind = np.asarray(kind)
    if len(points) < MIN_TAXELS:
        return []
    tree = cKDTree(points)
    kinds_thermal = np.array([k is PadKind.THERMAL for k in geometry.kinds])
    taxel_pads = ~kinds_thermal
    template = geometry.offsets_m
    everything = np.ones(len(points), bool)
    # first the well-seen modules, around their centre pads; then whatever is left, anchored
    # on any pad (a module whose centre pad was not seen, or cut by the view's edge)
    pads = _FusedPads(points, normals, kind, tree)
    hypotheses = _hypotheses(
        pads,
        np.flatnonzero(kind == "taxel"),
        [geometry.centre_pad],
        everything,
        template,
        kinds_thermal,
        WELL_SEEN_TAXELS,
    )
    symmetries = symmetric_rotations(geometry)
    claimed = np.zeros(len(points), bool)
    modules: list[ObservedModule] = []
    _accept(hypotheses, claimed, modules, pads, template, kinds_thermal, symmetries)
    left = np.flatnonzero(~claimed & (kind == "taxel"))
    if len(left) >= MIN_TAXELS:
        hypotheses = _hypotheses(
            pads,
            left,
            list(np.flatnonzero(taxel_pads)),
            ~claimed,
            template,
            kinds_thermal,
            MIN_TAXELS,
        )
        _accept(hypotheses, claimed, modules, pads, template, kinds_thermal, symmetries)
    return modules


def _hypotheses(
    pads: _FusedPads,
    candidates,
    anchor_pads,
    available,
    template,
    kinds_thermal,
    min_taxels,
):
    """Best template placement (score, pad index, pad_of (12,)) around each candidate pad,
    taken as each of ``anchor_pads`` in turn, using only ``available`` pads."""
    points, normals, kind, tree = pads.points, pads.normals, pads.kind, pads.tree
    taxel_pads = ~kinds_thermal
    pitch = np.sort(np.linalg.norm(template - template[taxel_pads][0], axis=1))[1]
    found = []
    for i in candidates:
        best = None
        for anchor in anchor_pads:
            rel = template - template[anchor]
            radius = np.linalg.norm(rel, axis=1)
            close = np.flatnonzero(taxel_pads & (radius > 0) & (radius < 1.3 * pitch))
            near = np.array(tree.query_ball_point(points[i], radius.max() + MATCH_M))
            near = near[available[near]] if len(near) else near
            if len(near) < MIN_TAXELS or not len(close):
                continue
            # tangent plane from the neighbourhood (the fused normal of one pad is noisier)
            normal = normals[near].mean(axis=0)
            normal /= np.linalg.norm(normal)
            local = (points[near] - points[i]) @ _tangent_basis(normal)
            planar = np.linalg.norm(local[:, :2], axis=1)
            ring = (planar > 0.7 * pitch) & (planar < 1.3 * pitch) & (kind[near] == "taxel")
            if ring.sum() < 2:
                continue
            observed = np.arctan2(local[ring, 1], local[ring, 0])
            angles = (observed[:, None] - np.arctan2(rel[close, 1], rel[close, 0])[None]).ravel()
            predicted = _turned(rel, angles)
            score, match = _match_score(predicted, local, kind[near], kinds_thermal)
            # the best few turns, each refitted to its pads: placed on one detection, the
            # right turn can score below a wrong one until the fit removes that pad's error
            refits = [
                _refined(float(score[a]), match[a], predicted[a], local, kind[near], kinds_thermal)
                for a in np.argsort(-score, kind="stable")[:REFINED_TURNS]
            ]
            top_score, top_match = max(refits, key=lambda r: r[0])
            if (top_match[taxel_pads] >= 0).sum() < min_taxels:
                continue
            if best is None or top_score > best[0]:
                pad_of = np.where(top_match >= 0, near[np.maximum(top_match, 0)], -1)
                best = (top_score, int(i), pad_of)
        if best is not None:
            found.append(best)
    found.sort(key=lambda h: -h[0])
    return found


def _refined(score, match, predicted, local, local_kind, kinds_thermal, rounds: int = 2):
    """(score, match (12,)) of a placement refitted to the pads it matched: the template is
    first placed on one detection, whose lifting error (up to ~1.5 mm) shifts every other pad
    and lowers the score, so that a wrong placement on a better-lifted pad could win; a 2D
    rigid fit to all matched pads removes that. Kept only where it scores higher.
    ``predicted`` (12, 2) the placement's pad positions and ``local`` (K, >= 2) the detections,
    both in the tangent plane, metres."""
    for _ in range(rounds):
        seen = match >= 0
        if seen.sum() < 3:
            break
        fit = fit_rigid_2d(predicted[seen], local[match[seen], :2])
        moved = predicted @ fit.rotation.T + fit.translation
        new_score, new_match = _match_score(moved[None], local, local_kind, kinds_thermal)
        if new_score[0] <= score:
            break
        score, match, predicted = float(new_score[0]), new_match[0], moved
    return score, match


def _accept(hypotheses, claimed, modules, pads: _FusedPads, template, kinds_thermal, symmetries):
    """Greedy, best first: a hypothesis becomes a module if its pads are still free."""
    points, kind = pads.points, pads.kind
    taxel_pads = ~kinds_thermal
    for _, i, pad_of in hypotheses:
        if claimed[i]:
            continue
        seen = pad_of[pad_of >= 0]
        if claimed[seen].sum() > 1:
            continue
        pad_of = np.where((pad_of >= 0) & claimed[pad_of.clip(0)], -1, pad_of)
        n_taxels = int((pad_of[taxel_pads] >= 0).sum())
        fit = _fit_module(template, pad_of, points)
        if fit is None or n_taxels < MIN_TAXELS:
            continue
        T, rms = fit
        claimed[pad_of[pad_of >= 0]] = True
        own = _labelling_score(pad_of, kind, kinds_thermal)
        alternatives = []
        for angle, permutation in symmetries:
            relabelled = np.full(len(pad_of), -1)
            relabelled[permutation[permutation >= 0]] = pad_of[permutation >= 0]
            c, s_ = np.cos(angle), np.sin(angle)
            Rz = np.eye(4)
            Rz[:2, :2] = [[c, s_], [-s_, c]]  # inverse rotation: T' = T @ Rz(-angle)
            alternatives.append(
                Labelling(T @ Rz, relabelled, _labelling_score(relabelled, kind, kinds_thermal))
            )
        seen_thermal = (pad_of[kinds_thermal] >= 0).any()
        if not seen_thermal and n_taxels < taxel_pads.sum():
            for M, permutation in lattice_placements(template, kinds_thermal, pad_of >= 0):
                relabelled = np.full(len(pad_of), -1)
                moved = permutation >= 0
                relabelled[permutation[moved]] = pad_of[moved]
                if any(np.array_equal(relabelled, other.pad_of) for other in alternatives):
                    continue  # one of the symmetric rotations
                score = _labelling_score(relabelled, kind, kinds_thermal)
                alternatives.append(Labelling(T @ np.linalg.inv(M), relabelled, score))
        modules.append(
            ObservedModule(
                T,
                pad_of,
                own,
                n_taxels,
                int((pad_of[kinds_thermal] >= 0).sum()),
                rms,
                tuple(alternatives),
            )
        )


def _labelling_score(pad_of: np.ndarray, kind: np.ndarray, kinds_thermal: np.ndarray) -> float:
    """Pads whose detected kind agrees with the template's; thermal pads count double."""
    seen = pad_of >= 0
    detected_thermal = np.zeros(len(pad_of), bool)
    detected_thermal[seen] = kind[pad_of[seen]] == "thermal"
    agree = seen & (detected_thermal == kinds_thermal)
    return float(np.sum(np.where(kinds_thermal, THERMAL_WEIGHT, 1.0) * agree))


def symmetric_rotations(geometry: ModuleGeometry, tolerance_m: float = 0.3e-3):
    """Rotations about the template origin that map most taxels onto taxels: (angle_rad,
    permutation (12,) int, pad j -> pad permutation[j] or -1) for each, identity excluded.
    For the 10-pad module: 120 and 240 degrees (its taxels are 3-fold symmetric)."""
    offsets = geometry.offsets_m
    taxels = np.array([k is PadKind.TAXEL for k in geometry.kinds])
    found = []
    for k in range(1, 6):
        angle = k * np.pi / 3
        c, s = np.cos(angle), np.sin(angle)
        rotated = offsets @ np.array([[c, -s], [s, c]]).T
        d = np.linalg.norm(rotated[:, None] - offsets[None], axis=-1)
        target = d.argmin(axis=1)
        ok = (d.min(axis=1) < tolerance_m) & (taxels == taxels[target])
        if ok[taxels].mean() >= 0.8:
            found.append((angle, np.where(ok, target, -1)))
    return found


def lattice_placements(template: np.ndarray, kinds_thermal: np.ndarray, seen: np.ndarray):
    """The other placements of the module template on its taxel lattice that put every
    ``seen`` (12,) bool pad on a pad of the same kind, each as (M (4, 4) the motion in the
    module frame, permutation (12,) int: template pad j lands on pad permutation[j], -1 off
    the template); the identity excluded. ``template`` (12, 2) metres, ``kinds_thermal``
    (12,) bool. Turns by multiples of 60 degrees and shifts by up to 3 pitches."""
    taxels = template[~kinds_thermal]
    gaps = np.linalg.norm(taxels[:, None] - taxels[None], axis=2)
    pitch = gaps[gaps > 0].min()
    i, j = np.argwhere(np.abs(gaps - pitch) < 1e-6)[0]
    step = taxels[j] - taxels[i]
    c60, s60 = 0.5, np.sqrt(3) / 2
    basis = np.array([step, [c60 * step[0] - s60 * step[1], s60 * step[0] + c60 * step[1]]])
    found = []
    for k in range(6):
        c, s = np.cos(k * np.pi / 3), np.sin(k * np.pi / 3)
        turned = template @ np.array([[c, -s], [s, c]]).T
        for p in range(-3, 4):
            for q in range(-3, 4):
                if k == 0 and p == 0 and q == 0:
                    continue
                shift = p * basis[0] + q * basis[1]
                gap = np.linalg.norm((turned + shift)[:, None] - template[None], axis=2)
                target = gap.argmin(axis=1)
                # a pad lands on the template's pad of its kind (pads sit on the lattice to
                # well under a twentieth of a pitch)
                lands = (gap.min(axis=1) < 0.05 * pitch) & (kinds_thermal[target] == kinds_thermal)
                if not lands[seen].all():
                    continue
                M = np.eye(4)
                M[:2, :2] = [[c, -s], [s, c]]
                M[:2, 3] = shift
                found.append((M, np.where(lands, target, -1)))
    return found


def _fit_module(template: np.ndarray, pad_of: np.ndarray, points: np.ndarray):
    """``(T_ref_module, rms)`` of the flat template fitted to its seen pads, or None."""
    seen = pad_of >= 0
    if seen.sum() < 3:
        return None
    local = np.c_[template, np.zeros(len(template))]
    fit = fit_rigid(local[seen], points[pad_of[seen]])
    return fit.transform, fit.rms
