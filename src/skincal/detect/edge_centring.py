"""Pad centres from their own edges, away from the board's edge.

A pad's rings (``pattern.centred_on_rings``) and its votes' peak weigh everything within a
radius or so of its outline, and on a module most pads have more than their outline there:
the 10-taxel triangle's nine outer pads lie 1.16 pad radii from the board's edge, so beside
them, on one side, lies the shell. On the twin's copper forearm (right forearm, seed
4800013) the pads found lay 1.45 % farther from their module's centre than the truth, and
the depth scale read from their pitch came out 1.3 % long.

Here each pad is looked at along ``RAYS`` rays from its centre. Each ray's profile across
the outline is matched to the capture's typical ray (the median over every pad's rays: the
look is learnt from the capture itself, filled, outlined, lighter or darker), which gives
how far out the outline lies on that ray. The shifts, ``t = rho + d . u`` for a pad moved
by ``d`` (``u`` the ray's direction), are fitted in least squares with outlying rays
dropped (``REJECT_MADS``). Where the modules placed over the pads and the module's outline
are known, the rays that leave the board before the end of the span sampled are not used:
the remaining arc holds only the pad's own outline.

Seen obliquely (``squash``, ``detect.foreshortening``), the rays follow the ellipse a round
pad projects to, and the fit is made on the skin facing the camera, then mapped back.
"""

from __future__ import annotations

import numpy as np

RAYS = 48
# the part of each ray matched, in pad radii: the outline lies at 1 (the capture's typical
# ray says where, so pads drawn larger or smaller than the pattern's are matched too)
SPAN = (0.6, 1.4)
# the largest shift looked for along a ray, in pad radii: the centres given are within a
# third of a radius (the step before searches that far)
MAX_SHIFT = 0.3
SHIFT_STEPS = 31
SPAN_SAMPLES = 33
REJECT_MADS = 3.0
ROUNDS = 2
# a pad is fitted from at least a quarter of its rays
MIN_RAYS = RAYS // 4


def ray_angles() -> np.ndarray:
    """(RAYS,) float64 radians: the directions of the rays, in the image."""
    return np.arange(RAYS) * 2 * np.pi / RAYS


def _directions(n: int, squash: np.ndarray | None) -> np.ndarray:
    """(n, RAYS, 2): each ray's step per pad radius, in pixels (the unit circle, or the
    ellipse of ``squash`` (n, 3))."""
    angles = ray_angles()
    unit = np.c_[np.cos(angles), np.sin(angles)]
    if squash is None:
        return np.broadcast_to(unit[None], (n, RAYS, 2))
    from skincal.detect.foreshortening import ellipse_points

    return ellipse_points(np.asarray(squash, float), unit)


def _profiles(gray, uv, radius_px, directions, radii) -> np.ndarray:
    """(N, RAYS, S): ``gray`` sampled along each ray at ``radii`` (S,) pad radii."""
    from scipy.ndimage import map_coordinates

    step = radius_px * radii[None, None, :]
    u = uv[:, 0, None, None] + step * directions[..., 0, None]
    v = uv[:, 1, None, None] + step * directions[..., 1, None]
    samples = map_coordinates(gray, [v.ravel(), u.ravel()], order=1, mode="nearest")
    return samples.reshape(u.shape)


def _unit_rows(x: np.ndarray) -> np.ndarray:
    x = x - x.mean(axis=-1, keepdims=True)
    return x / (np.linalg.norm(x, axis=-1, keepdims=True) + 1e-12)


def outline_shifts(
    gray: np.ndarray,
    uv: np.ndarray,
    radius_px: float,
    used: np.ndarray,
    squash: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(N, RAYS) float64 pixels, how far out each pad's outline lies along each ray against
    the capture's typical ray (the median of the ``used`` (N, RAYS) bool rays), as on skin
    facing the camera; and (N, RAYS) bool which rays found it within ``MAX_SHIFT``."""
    directions = _directions(len(uv), squash)
    wide = np.linspace(SPAN[0] - MAX_SHIFT, SPAN[1] + MAX_SHIFT, 2 * SPAN_SAMPLES - 1)
    rays = _profiles(gray, uv, radius_px, directions, wide)[used]
    typical = np.median(rays - rays.mean(axis=1, keepdims=True), axis=0)
    span = np.linspace(SPAN[0], SPAN[1], SPAN_SAMPLES)
    seen = _unit_rows(_profiles(gray, uv, radius_px, directions, span))
    shifts = np.linspace(-MAX_SHIFT, MAX_SHIFT, SHIFT_STEPS)
    # the typical ray moved out by each shift, correlated with every ray
    templates = _unit_rows(np.stack([np.interp(span - s, wide, typical) for s in shifts]))
    score = np.einsum("nas,ks->kna", seen, templates)
    best = np.argmax(score, axis=0)
    inner = np.clip(best, 1, SHIFT_STEPS - 2)
    n, a = np.indices(best.shape)
    below, at, above = score[inner - 1, n, a], score[inner, n, a], score[inner + 1, n, a]
    curvature = below - 2 * at + above
    peaked = curvature < 0  # the parabola through the best shift and its neighbours
    peak = np.where(peaked, 0.5 * (below - above) / np.where(peaked, curvature, -1.0), 0.0)
    step = shifts[1] - shifts[0]
    found = (best > 0) & (best < SHIFT_STEPS - 1)
    return (shifts[inner] + peak * step) * radius_px, found


def _robust_fit(shift: np.ndarray, weight: np.ndarray, design: np.ndarray):
    """(N, C) least-squares coefficients of ``shift`` (N, RAYS) on ``design`` (RAYS, C) with
    the rays ``weight`` (N, RAYS) gives, rays more than ``REJECT_MADS`` from the fit dropped
    once; and (N,) bool the pads of at least ``MIN_RAYS`` rays (the others' are 0)."""
    for _ in range(2):
        fitted = weight.sum(axis=1) >= MIN_RAYS
        normal = np.einsum("na,ai,aj->nij", weight, design, design)
        normal[~fitted] = np.eye(design.shape[1])
        right = np.einsum("na,ai,na->ni", weight, design, shift)
        coefficients = np.linalg.solve(normal, right[..., None])[..., 0]
        residual = shift - coefficients @ design.T
        off = np.where(weight > 0, np.abs(residual), np.nan)
        off[~(weight > 0).any(axis=1)] = 0.0
        spread = np.nanmedian(off, axis=1)
        weight = weight * (np.abs(residual) <= REJECT_MADS * 1.4826 * spread[:, None] + 1e-9)
    return np.where(fitted[:, None], coefficients, 0.0), fitted


def _fitted_shifts(
    shift: np.ndarray, used: np.ndarray, groups: np.ndarray | None = None
) -> np.ndarray:
    """(N, 2) pixels each pad's centre moves by, from its outline's ``shift`` (N, RAYS) along
    the ``used`` (N, RAYS) rays: ``t = rho + d . u`` in least squares (``_robust_fit``).
    Where ``groups`` (N,) int puts pads together (a module's; -1: none), ``rho``, how far the
    outline lies beyond the typical ray's, is the group's (the median of its pads' own): a
    module's pads are alike and seen at one scale, and a pad seen along one side of its
    outline only (a module's corner pad, the board's edge on two sides) cannot tell a larger
    outline from a shift towards that side. 0 for a pad of fewer than ``MIN_RAYS``."""
    angles = ray_angles()
    weight = used.astype(float)
    design = np.c_[np.ones(RAYS), np.cos(angles), np.sin(angles)]
    with_rho, fitted = _robust_fit(shift, weight, design)
    if groups is None:
        return with_rho[:, 1:]
    groups = np.asarray(groups, int)
    rho = with_rho[:, 0].copy()
    for group in np.unique(groups[fitted & (groups >= 0)]):
        members = groups == group
        rho[members] = np.median(with_rho[members & fitted, 0])
    moves, _ = _robust_fit(shift - rho[:, None], weight, design[:, 1:])
    return np.where((groups >= 0)[:, None], moves, with_rho[:, 1:])


def centred_on_edges(
    gray: np.ndarray,
    uv: np.ndarray,
    radius_px: float,
    on_board: np.ndarray | None = None,
    squash: np.ndarray | None = None,
    modules: np.ndarray | None = None,
) -> np.ndarray:
    """(N, 2) float64: the pads ``uv`` (N, 2) pixels of ``gray`` (H, W) float32, of about
    ``radius_px``, centred on their outlines. ``on_board`` (N, RAYS) bool: the rays that
    stay on the pad's module board for the span sampled (``rays_on_board``; default all:
    on a drawn module, whose outer pads' rays meet the shell, that puts them up to 2 % of
    their distance from the module's centre off, inwards or outwards by the look);
    ``squash`` (N, 3): how each pad is foreshortened; ``modules`` (N,) int: which placed
    module each pad is on (-1: none), whose pads share their outline's size
    (``_fitted_shifts``). A pad with fewer than ``MIN_RAYS``
    rays to fit, and the pads of a capture of fewer than 5, stay where they are."""
    uv = np.asarray(uv, float).reshape(-1, 2).copy()
    if len(uv) < 5:
        return uv
    used = np.ones((len(uv), RAYS), bool) if on_board is None else np.asarray(on_board, bool)
    if not used.any():
        return uv
    # on the skin facing the camera -> in the image: by Q's square root (rows S e_x, S e_y)
    root = None
    if squash is not None:
        from skincal.detect.foreshortening import ellipse_points

        root = ellipse_points(np.asarray(squash, float), np.eye(2))
    for _ in range(ROUNDS):
        shift, found = outline_shifts(gray, uv, radius_px, used, squash)
        move = _fitted_shifts(shift, used & found, modules)
        if root is not None:
            move = np.einsum("nji,nj->ni", root, move)
        uv += np.clip(move, -MAX_SHIFT * radius_px, MAX_SHIFT * radius_px)
    return uv


def rays_on_board(
    pads: np.ndarray, turn: np.ndarray, radius_pitches: float, module_pads, outline
) -> np.ndarray:
    """(N, RAYS) bool: for pads of the layout ``pads`` (N,) int (-1: on no placed module,
    no ray) on modules turned by ``turn`` (N,) radians in the image, the rays that stay on
    the board ``outline`` (V, 2) pitches, the layout's frame of ``module_pads`` (K, 2)
    pitches, for the whole span sampled (``SPAN[1] + MAX_SHIFT`` pad radii of
    ``radius_pitches``)."""
    pads = np.asarray(pads, int)
    reach = (SPAN[1] + MAX_SHIFT) * radius_pitches
    keep = np.zeros((len(pads), RAYS), bool)
    on = pads >= 0
    if not on.any():
        return keep
    angles = ray_angles()[None] - np.asarray(turn, float)[on, None]  # in the layout's frame
    start = np.asarray(module_pads, float)[pads[on]][:, None, :]
    direction = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    keep[on] = _distance_to_outline(start, direction, np.asarray(outline, float)) >= reach
    return keep


def _distance_to_outline(start: np.ndarray, direction: np.ndarray, outline: np.ndarray):
    """(...) the distance from each ``start`` (..., 2) along ``direction`` (..., 2, unit) to
    the closed polygon ``outline`` (V, 2) (inf where the ray meets none of its sides)."""
    distance = np.full(np.broadcast_shapes(start.shape, direction.shape)[:-1], np.inf)
    for a, b in zip(outline, np.roll(outline, -1, axis=0), strict=True):
        side = b - a
        # start + t direction = a + s side
        det = direction[..., 1] * side[0] - direction[..., 0] * side[1]
        rel = a - start
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (rel[..., 1] * side[0] - rel[..., 0] * side[1]) / det
            s = (direction[..., 0] * rel[..., 1] - direction[..., 1] * rel[..., 0]) / det
        hit = (np.abs(det) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
        distance = np.where(hit, np.minimum(distance, t), distance)
    return distance
