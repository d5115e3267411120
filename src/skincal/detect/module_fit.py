"""Modules completed from the pads found: the part's module layout placed over them.

Geometry (``detect.pattern``) finds most of a module's pads but misses the faint ones: at its
edges, in soft focus, under glare. A module's pads lie on its own layout (the iCub triangle:
10 taxels in rows of 4-3-2-1). Two neighbouring pads found place that layout (a similarity:
position, turn and scale in the image), in as many ways as the layout has neighbouring pads.
Each placement is scored by the evidence of a pad at every place it predicts, less the
evidence at the places between its pads, where there is none. The right placement has pads
where it predicts them and none between; a wrong one puts pads between its places. The
chosen placements then add the pads they predict where the evidence beats the evidence
between pads: at every place between the placement's own pads, and at most places between
pads of the chosen placements on the skin (over pads in large groups: the capture's own
contrast, not a constant). Added pads
must have the colour of the skin's pads; the caller then keeps only large groups
(``pattern.find_pads``).

The evidence of a pad at a pixel is ``pattern.radial_votes`` (a round outline there) times
its ``likeness_map`` (rings like the capture's typical pad), at the pads' radius.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from skincal.detect.pattern import (
    MIN_CLUSTER,
    MIN_VOTES,
    PROFILE_FLOOR,
    PadCandidates,
    PadEdges,
    in_large_clusters,
    of_pads_colour,
    radial_profiles,
    radial_votes,
)

# Two pads of a module are neighbours when they lie one pitch apart, within this share
NEIGHBOUR_SHARE = 0.1
# A found pad belongs to a placement when it lies within this share of a pitch of one of its
# places (``detect.lattice``'s pads sit within a quarter pitch of the lattice's points)
ON_PLACE_PITCHES = 0.3
# A placement is a module when it holds at least this many found pads: two place it, a third
# confirms it
MIN_FOUND = 3
# A predicted pad is looked for within this share of a pitch of its place: a module on a
# curved part is not a flat similarity of its layout, and a pad's found centre is a pixel or
# two off
SEARCH_PITCHES = 0.2
# A predicted pad is kept when its evidence beats its own placement's places between pads and
# this percentile of the evidence at all the chosen placements' places between pads (a tenth
# of those places, which hold no pad, would pass: the rate of false pads among the predicted)
BETWEEN_PERCENTILE = 90.0


def _neighbours(module_pads: np.ndarray) -> np.ndarray:
    """(K, K) bool: which pads of ``module_pads`` (K, 2) in pitches lie one pitch apart."""
    gaps = np.linalg.norm(module_pads[:, None] - module_pads[None], axis=2)
    return np.abs(gaps - 1.0) <= NEIGHBOUR_SHARE


def module_neighbours(module_pads: np.ndarray) -> np.ndarray:
    """(M, 2) int: the ordered pairs (i, j) of the pads of ``module_pads`` (K, 2) in pitches
    that are neighbours (one pitch apart), both ways round."""
    return np.argwhere(_neighbours(module_pads))


def between_points(module_pads: np.ndarray) -> np.ndarray:
    """(B, 2) float64 pitches: the centres of the triangles of three mutual neighbours among
    ``module_pads`` (K, 2): places inside the module where no pad lies."""
    near = _neighbours(module_pads)
    k = len(module_pads)
    centres = [
        module_pads[[a, b, c]].mean(axis=0)
        for a in range(k)
        for b in range(a + 1, k)
        for c in range(b + 1, k)
        if near[a, b] and near[a, c] and near[b, c]
    ]
    return np.array(centres).reshape(-1, 2)


def likeness_map(gray: np.ndarray, radius_px: float, typical: np.ndarray) -> np.ndarray:
    """(H, W) float32 in [-1, 1]: at every pixel, the correlation of the rings of ``gray``
    (H, W) float32 around it with ``typical`` (12,) a unit radial profile
    (``pattern.radial_profiles``'s rings, out to 1.15 radii of ``radius_px``): the likeness of
    ``pattern.profile_likeness`` everywhere at once, each ring's mean a convolution with a
    ring one pixel wide. Flat spots are 0."""
    import cv2

    rings = []
    for rho in np.linspace(0.0, 1.15 * radius_px, len(typical)):
        if rho < 0.5:
            rings.append(gray)
            continue
        half = int(np.ceil(rho + 1))
        yy, xx = np.mgrid[-half : half + 1, -half : half + 1]
        kernel = np.clip(1.0 - np.abs(np.hypot(xx, yy) - rho), 0.0, None).astype(np.float32)
        rings.append(cv2.filter2D(gray, -1, kernel / kernel.sum(), borderType=cv2.BORDER_REPLICATE))
    profile = np.stack(rings, axis=-1)
    profile -= profile.mean(axis=-1, keepdims=True)
    norm = np.linalg.norm(profile, axis=-1)
    like = (profile @ typical.astype(np.float32)) / np.maximum(norm, 1e-9)
    return np.where(norm < PROFILE_FLOOR * np.sqrt(len(typical)), 0.0, like).astype(np.float32)


def pad_evidence(
    gray: np.ndarray, pads_uv: np.ndarray, radius_px: float, votes: np.ndarray | None = None
) -> np.ndarray:
    """(H, W) float32 >= 0: how much each pixel of ``gray`` (H, W) float32 looks like the
    centre of a pad of ``radius_px`` like the pads ``pads_uv`` (N, 2) pixels: its outline's
    votes (``votes``, default ``pattern.radial_votes`` of ``gray``) times its rings' likeness
    to theirs, where positive."""
    if votes is None:
        votes = radial_votes(gray, radius_px)
    typical = radial_profiles(gray, pads_uv, radius_px).mean(axis=0)
    norm = np.linalg.norm(typical)
    if norm < 1e-9:
        return np.zeros(gray.shape, np.float32)
    return votes * np.clip(likeness_map(gray, radius_px, typical / norm), 0.0, 1.0)


def placements(uv: np.ndarray, pitch_px: float, module_pads: np.ndarray) -> np.ndarray:
    """(P, 2) complex: the similarities ``z -> a * z + b`` (layout pitches to pixels, points
    as complex numbers) that put a pair of neighbouring layout pads on a pair of neighbouring
    points of ``uv`` (N, 2) pixels (0.6-1.4 pitches of ``pitch_px`` apart)."""
    from scipy.spatial import cKDTree

    if len(uv) < 2:
        return np.zeros((0, 2), complex)
    pairs = cKDTree(uv).query_pairs(1.4 * pitch_px, output_type="ndarray")
    if not len(pairs):
        return np.zeros((0, 2), complex)
    gap = np.linalg.norm(uv[pairs[:, 0]] - uv[pairs[:, 1]], axis=1)
    # one way round: the layout's neighbours come both ways round, and (i, j) on (a, b)
    # is the placement (j, i) on (b, a)
    pairs = pairs[gap >= 0.6 * pitch_px]
    z = uv[:, 0] + 1j * uv[:, 1]
    layout = module_pads[:, 0] + 1j * module_pads[:, 1]
    i, j = module_neighbours(module_pads).T
    scale = (z[pairs[:, 1], None] - z[pairs[:, 0], None]) / (layout[j] - layout[i])[None]
    shift = z[pairs[:, 0], None] - scale * layout[i][None]
    return np.stack([scale.ravel(), shift.ravel()], axis=1)


def _placed(similarity: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(P, K, 2) pixels: ``points`` (K, 2) pitches under each of ``similarity`` (P, 2)."""
    z = (points[:, 0] + 1j * points[:, 1])[None] * similarity[:, :1] + similarity[:, 1:]
    return np.stack([z.real, z.imag], axis=-1)


def _sampled(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """``image`` (H, W) at the nearest pixel of each of ``uv`` (..., 2); 0 outside."""
    h, w = image.shape
    u, v = np.round(uv[..., 0]).astype(int), np.round(uv[..., 1]).astype(int)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    return np.where(inside, image[np.clip(v, 0, h - 1), np.clip(u, 0, w - 1)], 0.0)


def completed_modules(
    color: np.ndarray, found: PadCandidates, module_pads: np.ndarray, edges=None
) -> PadCandidates:
    """``found`` (pads of ``color`` (H, W, 3) uint8 RGB, from ``pattern.find_pads``) and the
    pads its modules miss: every placement of the layout ``module_pads`` (K, 2) pitches that
    holds ``MIN_FOUND`` found pads and scores better than any other over them
    (``placements``, module docstring) adds the pads it predicts where the evidence is
    stronger than between pads. Added pads have ``triangles`` 0. ``edges``: the image's
    ``pattern.PadEdges`` where the caller has them."""
    import cv2

    if len(found) < MIN_FOUND or found.pitch_px <= 0:
        return found
    gray = cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255
    # votes over the whole image, as the pads were found; the rest only a module's width
    # about the pads found, where modules can lie
    votes = (edges or PadEdges(gray)).votes(found.radius_px)
    margin = (np.ptp(module_pads, axis=0).max() + 1.0) * found.pitch_px
    h, w = gray.shape
    left, top = np.maximum(np.floor(found.uv.min(axis=0) - margin), 0).astype(int)
    right, bottom = np.minimum(np.ceil(found.uv.max(axis=0) + margin) + 1, (w, h)).astype(int)
    window = np.s_[top:bottom, left:right]
    offset = np.array([left, top], float)
    inside = replace(found, uv=found.uv - offset)
    # what the skin's pads look like: the pads in large groups, where there are some
    # (blobs of clutter among the pads found come a few together)
    grouped = in_large_clusters(found.uv, found.pitch_px)
    skin = inside.uv[grouped] if grouped.sum() >= MIN_FOUND else inside.uv
    evidence = pad_evidence(gray[window], skin, found.radius_px, votes[window])
    added = _predicted_pads(
        color[window], gray[window], evidence, inside, skin, module_pads, grouped
    )
    added_votes = _sampled(votes[window], added)
    return replace(
        found,
        uv=np.vstack([found.uv, added + offset]),
        votes=np.concatenate([found.votes, added_votes]),
        likeness=np.concatenate(
            [found.likeness, _sampled(evidence, added) / np.maximum(added_votes, 1e-9)]
        ),
        triangles=np.concatenate([found.triangles, np.zeros(len(added), int)]),
    )


def _predicted_pads(
    color: np.ndarray,
    gray: np.ndarray,
    evidence: np.ndarray,
    found: PadCandidates,
    skin_uv: np.ndarray,
    module_pads: np.ndarray,
    grouped: np.ndarray,
) -> np.ndarray:
    """(M, 2) float64 pixels: the pads ``completed_modules`` adds to ``found``, with
    ``evidence`` (H, W) the ``pad_evidence`` of ``color`` (H, W, 3) and ``gray`` (H, W),
    ``skin_uv`` (S, 2) the pads whose colour is the skin's, and ``grouped`` (N,) bool which
    found pads lie in large groups."""
    import cv2
    from scipy.spatial import cKDTree

    pitch, radius = found.pitch_px, found.radius_px
    reach = max(1, int(round(SEARCH_PITCHES * pitch)))
    best_near = cv2.dilate(evidence, np.ones((2 * reach + 1, 2 * reach + 1), np.uint8))

    similarity = placements(found.uv, pitch, module_pads)
    between = between_points(module_pads)
    places = _placed(similarity, module_pads)
    at_pads = _sampled(best_near, places)
    at_between = _sampled(best_near, _placed(similarity, between))
    score = at_pads.sum(axis=1) - at_between.sum(axis=1) * len(module_pads) / max(len(between), 1)

    tree = cKDTree(found.uv)
    nearest = tree.query(places)
    chosen = _chosen(score, *nearest, ON_PLACE_PITCHES * pitch, len(found))
    if not chosen:
        return np.zeros((0, 2))
    # the contrast between pads measured on the skin: placements over blobs of clutter (a
    # few together, not in a large group) see other contrasts
    on_skin = [p for p, free in chosen if grouped[nearest[1][p][~free]].all()]
    floor = np.percentile(
        np.concatenate([at_between[p] for p in on_skin or [p for p, _ in chosen]]),
        BETWEEN_PERCENTILE,
    )
    predicted = np.concatenate(
        [places[p][free & (at_pads[p] > max(floor, at_between[p].max()))] for p, free in chosen]
    )
    added = _peaks_near(evidence, predicted, reach)
    added = added[of_pads_colour(color, added, radius, pitch, reference_uv=skin_uv)]
    if not len(added):
        return added
    added = added[tree.query(added)[0] > 0.5 * pitch]
    from skincal.detect.peaks import suppress_close

    return added[suppress_close(added, _sampled(evidence, added), 0.5 * pitch)]


def _chosen(
    score: np.ndarray,
    distance: np.ndarray,
    index: np.ndarray,
    tolerance_px: float,
    count: int,
    min_found: int = MIN_FOUND,
) -> list[tuple[int, np.ndarray]]:
    """The placements chosen, best first, each as (its row, (K,) bool its places without a
    found pad): ``score`` (P,), ``distance`` and ``index`` (P, K) each place's nearest found
    pad (of ``count``). A placement is chosen when it scores above 0, holds ``min_found``
    found pads within ``tolerance_px`` of its places, and none that a better one holds."""
    from scipy.sparse import csr_matrix

    on = distance < tolerance_px
    # only the placements that could be chosen take part (most hold too few pads)
    candidates = np.flatnonzero((score > 0) & (on.sum(axis=1) >= min_found))
    on, index, score = on[candidates], index[candidates], score[candidates]
    rows = np.repeat(np.arange(len(candidates)), on.sum(axis=1))
    holds = csr_matrix((np.ones(len(rows)), (rows, index[on])), shape=(len(candidates), count))
    valid = np.ones(len(candidates), bool)
    taken = np.zeros(count)
    chosen = []
    while valid.any():
        best = int(np.argmax(np.where(valid, score, -np.inf)))
        chosen.append((int(candidates[best]), ~on[best]))
        taken[index[best][on[best]]] = 1.0
        valid &= holds @ taken == 0
    return chosen


def _peaks_near(evidence: np.ndarray, uv: np.ndarray, reach: int) -> np.ndarray:
    """(N, 2) float64: each point of ``uv`` (N, 2) pixels moved to the strongest pixel of
    ``evidence`` (H, W) within ``reach`` pixels, to a fraction of a pixel
    (``peaks.subpixel``). Not centred again on their rings: on the twin's tuning frames
    (seeds 3100000) more added pads lay within 3 px of the truth at the evidence's peak
    (dark 84 to 98 %, gold 53 to 75 %)."""
    from skincal.detect.peaks import subpixel

    h, w = evidence.shape
    peaks = np.zeros((len(np.asarray(uv).reshape(-1, 2)), 2), int)
    for row, (u, v) in enumerate(np.asarray(uv, float).reshape(-1, 2)):
        u0 = int(np.clip(round(u), 0, w - 1))
        v0 = int(np.clip(round(v), 0, h - 1))
        top, left = max(0, v0 - reach), max(0, u0 - reach)
        window = evidence[top : v0 + reach + 1, left : u0 + reach + 1]
        dv, du = np.unravel_index(np.argmax(window), window.shape)
        peaks[row] = (left + du, top + dv)
    return subpixel(evidence, peaks, half=1)


def on_module_places(
    uv: np.ndarray, seed_uv: np.ndarray, pitch_px: float, module_pads: np.ndarray
) -> np.ndarray:
    """(N,) bool: the points of ``uv`` (N, 2) pixels that lie on a place of a module placed
    over the pads ``seed_uv`` (S, 2) pixels (``placements``, ``pitch_px`` their pitch): a
    pad another detector found there belongs to a module the seeds show. Placements are
    scored by the points of both on their places less those between their pads, and chosen
    as in ``completed_modules`` (``MIN_FOUND`` seeds each, no seed in two)."""
    from scipy.spatial import cKDTree

    uv = np.asarray(uv, float).reshape(-1, 2)
    seed_uv = np.asarray(seed_uv, float).reshape(-1, 2)
    keep = np.zeros(len(uv), bool)
    if len(seed_uv) < MIN_FOUND or not len(uv) or pitch_px <= 0:
        return keep
    similarity = placements(seed_uv, pitch_px, module_pads)
    if not len(similarity):
        return keep
    tolerance = ON_PLACE_PITCHES * pitch_px
    places = _placed(similarity, module_pads)
    score = _points_score(cKDTree(np.vstack([seed_uv, uv])), similarity, module_pads, tolerance)
    chosen = _chosen(score, *cKDTree(seed_uv).query(places), tolerance, len(seed_uv))
    if not chosen:
        return keep
    kept_places = np.concatenate([places[p] for p, _ in chosen])
    return cKDTree(kept_places).query(uv)[0] < tolerance


def layout_symmetries(module_pads: np.ndarray) -> list[tuple[complex, complex, bool]]:
    """The similarities that map the layout ``module_pads`` (K, 2) pitches onto itself, each
    as (a, b, mirrored): ``z -> a z + b``, or ``a conj(z) + b`` where mirrored (points as
    complex numbers); the identity first. The iCub triangle's taxels have 6: turns by 120
    degrees and mirrors, which only its thermal pads tell apart."""
    z = module_pads[:, 0] + 1j * module_pads[:, 1]
    i, j = module_neighbours(module_pads)[0]
    found: list[tuple[complex, complex, bool]] = []
    for a, b in module_neighbours(module_pads):
        for mirrored in (False, True):
            zi, zj = (np.conj(z[i]), np.conj(z[j])) if mirrored else (z[i], z[j])
            scale = (z[b] - z[a]) / (zj - zi)
            shift = z[a] - scale * zi
            moved = scale * (np.conj(z) if mirrored else z) + shift
            onto = np.abs(moved[:, None] - z[None]).min(axis=1).max() < NEIGHBOUR_SHARE
            same = any(
                abs(scale - s) < 1e-6 and abs(shift - t) < 1e-6 and mirrored == m
                for s, t, m in found
            )
            if onto and not same:
                found.append((complex(scale), complex(shift), mirrored))
    found.sort(key=lambda g: (g[2], abs(g[0] - 1) + abs(g[1])))
    return found


def thermal_pads(
    color: np.ndarray,
    pads: PadCandidates,
    module_pads: np.ndarray,
    module_thermal: np.ndarray,
    thermal_radius_px: float,
) -> np.ndarray:
    """(M, 2) float64 pixels: the thermal pads of the modules placed over ``pads`` (the
    taxels found in ``color`` (H, W, 3), ``pattern.find_pads``), where the image tells them.

    A module's taxels do not tell its turn (``layout_symmetries``); its thermal pads
    ``module_thermal`` (T, 2), in the layout's pitches, do. For each module placed over the
    pads (most of its places holding a pad, ``MIN_CLUSTER``), every symmetry puts the thermal
    pads at some of the places between its taxels. The set whose weaker place shows the most
    round outline of ``thermal_radius_px`` (``pattern.radial_votes``) is the module's, if
    both its places show a pad's outline (``pattern.MIN_VOTES``) and more than every place
    between the module's taxels where no symmetry puts a thermal pad, and neither lies on a
    taxel found (the module would be placed a pitch off). A module whose thermal pads the
    image does not tell apart gives none."""
    import cv2
    from scipy.spatial import cKDTree

    pitch = pads.pitch_px
    if len(pads) < MIN_CLUSTER or pitch <= 0:
        return np.zeros((0, 2))
    gray = cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255
    votes = radial_votes(gray, thermal_radius_px)
    reach = max(1, int(round(SEARCH_PITCHES * pitch)))
    best_near = cv2.dilate(votes, np.ones((2 * reach + 1, 2 * reach + 1), np.uint8))
    similarity = _modules_over(pads.uv, pitch, module_pads, MIN_CLUSTER)
    layout_thermal = module_thermal[:, 0] + 1j * module_thermal[:, 1]
    # the thermal pads under each symmetry (one entry per distinct set of places), and the
    # places between taxels where no symmetry puts one: a module's places that hold no pad
    sets: list[np.ndarray] = []
    for a, b, mirrored in layout_symmetries(module_pads):
        z = a * (np.conj(layout_thermal) if mirrored else layout_thermal) + b
        if not any(np.abs(z[:, None] - other[None]).min(axis=1).max() < 0.1 for other in sets):
            sets.append(z)
    between = between_points(module_pads)
    between = between[:, 0] + 1j * between[:, 1]
    thermal_places = np.concatenate(sets)
    empty = between[np.abs(between[:, None] - thermal_places[None]).min(axis=1) > 0.1]
    taxels = cKDTree(pads.uv)
    found = []
    for scale, shift in similarity:

        def strength(z, scale=scale, shift=shift):
            w = scale * z + shift
            return _sampled(best_near, np.stack([w.real, w.imag], axis=-1))

        per_set = [strength(z) for z in sets]
        best = int(np.argmax([v.min() for v in per_set]))
        # both of the module's thermal pads are round outlines (as a pad is found,
        # ``pattern.MIN_VOTES``), more so than any place of it that holds no pad (on a plain
        # lattice one set of the three would pass that by chance in a module of twelve)
        weaker = per_set[best].min()
        if len(empty) and weaker >= MIN_VOTES and weaker > strength(empty).max():
            w = scale * sets[best] + shift
            places = np.stack([w.real, w.imag], axis=1)
            # a thermal pad on a taxel found: the module is placed off its pads
            if taxels.query(places)[0].min() > ON_PLACE_PITCHES * pitch:
                found.append(places)
    if not found:
        return np.zeros((0, 2))
    return _peaks_near(votes, np.concatenate(found), reach)


def pads_in_modules(uv: np.ndarray, pitch_px: float, module_pads: np.ndarray) -> np.ndarray:
    """(N,) bool: the points of ``uv`` (N, 2) pixels on a place of a module placed over them
    (``MIN_FOUND`` points or more on its places, ``_modules_over``): pads that the module's
    layout explains, where blobs of clutter on a lattice of their own are not."""
    from scipy.spatial import cKDTree

    on = np.zeros(len(uv), bool)
    similarity = _modules_over(uv, pitch_px, module_pads, MIN_FOUND)
    if len(uv) and len(similarity):
        places = _placed(similarity, module_pads).reshape(-1, 2)
        on = cKDTree(places).query(uv)[0] < ON_PLACE_PITCHES * pitch_px
    return on


def module_support(uv: np.ndarray, pitch_px: float, module_pads: np.ndarray) -> np.ndarray:
    """(N,) int: for each point of ``uv`` (N, 2) pixels, how many of the points lie on the
    places of the module placed over it (``pads_in_modules``; 0: on none). The skin's pads
    fill their modules; blobs of clutter that fit the layout by chance fill few places."""
    from scipy.spatial import cKDTree

    support = np.zeros(len(uv), int)
    similarity = _modules_over(uv, pitch_px, module_pads, MIN_FOUND) if len(uv) else []
    if not len(similarity):
        return support
    tolerance = ON_PLACE_PITCHES * pitch_px
    distance, index = cKDTree(uv).query(
        _placed(similarity, module_pads), distance_upper_bound=tolerance
    )
    on = distance < tolerance
    for module in range(len(similarity)):
        support[index[module][on[module]]] = on[module].sum()
    return support


def module_places(
    uv: np.ndarray, pitch_px: float, module_pads: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point of ``uv`` (N, 2) pixels: (N,) int the pad of ``module_pads`` (K, 2)
    pitches whose place it lies on, on a module placed over the points (``pads_in_modules``;
    -1: none), (N,) float64 radians, that module's turn in the image, and (N,) int which
    module that is (-1: none)."""
    from scipy.spatial import cKDTree

    pads, turn = np.full(len(uv), -1), np.zeros(len(uv))
    similarity = _modules_over(uv, pitch_px, module_pads, MIN_FOUND) if len(uv) else []
    if not len(similarity):
        return pads, turn, pads.copy()
    distance, index = cKDTree(_placed(similarity, module_pads).reshape(-1, 2)).query(uv)
    on = distance < ON_PLACE_PITCHES * pitch_px
    module, pad = np.divmod(index, len(module_pads))
    return (
        np.where(on, pad, -1),
        np.where(on, np.angle(similarity[module, 0]), 0.0),
        np.where(on, module, -1),
    )


def _modules_over(
    uv: np.ndarray, pitch_px: float, module_pads: np.ndarray, min_found: int
) -> np.ndarray:
    """(M, 2) complex: the similarities (``placements``) of the modules placed over the
    points ``uv`` (N, 2) pixels: scored by the points on their places less those between
    their pads, chosen best first, each holding ``min_found`` points and none in two."""
    from scipy.spatial import cKDTree

    similarity = placements(uv, pitch_px, module_pads)
    if not len(similarity):
        return similarity
    tolerance = ON_PLACE_PITCHES * pitch_px
    tree = cKDTree(uv)
    # only places within the tolerance count: the search stops there (index len(uv): none)
    distance, index = tree.query(_placed(similarity, module_pads), distance_upper_bound=tolerance)
    # a placement holding fewer than ``min_found`` points is never chosen: not scored (most
    # are such, and scoring is most of the time a frame's modules take)
    able = (distance < tolerance).sum(axis=1) >= min_found
    similarity, distance, index = similarity[able], distance[able], index[able]
    score = _points_score(tree, similarity, module_pads, tolerance, distance < tolerance)
    chosen = _chosen(score, distance, index, tolerance, len(uv), min_found)
    return similarity[[p for p, _ in chosen]].reshape(-1, 2)


def _points_score(
    tree, similarity: np.ndarray, module_pads: np.ndarray, tolerance_px: float, on_pads=None
):
    """(P,) float: for each placement ``similarity`` (P, 2), its places holding a point of
    ``tree`` (a cKDTree of pixels, within ``tolerance_px``; ``on_pads`` (P, K) bool where the
    caller has them) less its places between pads holding one, scaled to as many places as
    pads."""
    near = {"distance_upper_bound": tolerance_px}
    if on_pads is None:
        on_pads = tree.query(_placed(similarity, module_pads), **near)[0] < tolerance_px
    between = between_points(module_pads)
    on_between = tree.query(_placed(similarity, between), **near)[0] < tolerance_px
    return on_pads.sum(axis=1) - on_between.sum(axis=1) * len(module_pads) / max(len(between), 1)
