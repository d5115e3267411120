"""Taxels a highlight washes out entirely, inferred from the lattice of the pads found around.

Under the strongest highlights a pad clips to the same white as the soldermask around it:
no network sees it and no disc stands out for ``detect.glare`` to find. But a module's 10
taxels lie on a triangular lattice (``Triangle_10pad``: rows of 4, 3, 2 and 1 pads, one pitch
apart; the thermal pads sit in two of its triangles, off the lattice), and a lattice point
can be predicted from the taxels found along a line through it: beyond two neighbours
(``2 B - A``) or between two taxels two pitches apart (``(A + C) / 2``). Over a few pixels the
image of the skin is close to affine, so such predictions agree where the point lies inside
a module; one outside the module (the shell, the gap to the next module) is reached along two
lines at most. So a washed-out taxel is one that ``MIN_DIRECTIONS`` lines predict to the same
spot, where the image is clipped and no detection lies.

The lattice also serves the detector three times more (step 9, ``detect.detector``): a
lattice point predicted along ``SCORED_DIRECTIONS`` lines where the pad still shows is a
candidate the two networks score there, a weak taxel detection that no line through two
others predicts (``on_lattice``) lies between pads, where most false detections are, and a
detection under glare, whose pad a highlight partly clipped, is moved halfway onto the
lattice of its neighbours (``pulled_onto_lattice``).

A lattice rather than the module's template (``model.module_geometry``): ``detect`` may
import ``capture`` and ``geometry`` only (design.md), and the calibration fills pads from the
template later, from every view (``identify.assemble``). Written here because no library
completes a point lattice from a few of its points under perspective.
"""

from __future__ import annotations

import numpy as np

from skincal.detect.glare import (
    CLEAR_PITCHES,
    MIN_CORE_LEAST_DN,
    PAD_RADIUS_PITCHES,
    SATURATED_DN,
    core_mean,
    least_and_brightest,
    pad_square_share,
)
from skincal.detect.peaks import suppress_close
from skincal.validate import check_rgb

# two taxel detections are neighbours on the lattice this far apart (pad pitches): a pitch,
# foreshortened to half of it at 60 degrees, and a little more for the perspective
NEIGHBOUR_PITCHES = (0.5, 1.25)
# a pair of taxels is two steps apart when its half is at least this share of both ends'
# nearest-neighbour distances: two neighbours one pitch apart would else put a point between
# them (on the tuning frames every false one of the first trial came so), and so would two
# taxels sqrt(3) pitches apart, across a rhombus of the lattice (half: 0.87 of a pitch)
HALF_OF_NEAREST = 0.9
# predictions within this many pitches of each other are one lattice point
AGREE_PITCHES = 0.3
# ... predicted along at least this many lines (at least ANGLE_DEG apart). With 2 lines, on
# the tuning frames and five 16-frame sets, 14 more taxels and 7 more false detections
# (3 lines: 12 more taxels, 1 more false detection)
MIN_DIRECTIONS = 3
ANGLE_DEG = 25.0
# the point is washed out: this share of the pad-sized square saturated, and its core near
# white in every channel (as for step 8's discs)
MIN_SATURATED_SHARE = 0.5
# a lattice point where the pad still shows is the networks' to judge (the detector scores
# it there, ``detector.LATTICE_THRESHOLD``): predicted along at least this many lines
SCORED_DIRECTIONS = 2
# a taxel detection lies on the lattice of the others when a line through two of them
# predicts it to within this many pitches
ON_LATTICE_PITCHES = 0.25
# a taxel detection under glare (a channel saturated within GLARE_NEAR_PX) is moved
# PULL_SHARE of the way to the median of the lattice predictions within PULL_PITCHES of it,
# when at least PULL_MIN_PREDICTIONS come: a highlight clips part of the pad, and the networks'
# centre leans off it, while the lattice comes from the neighbours. 0.5 of the way: misses /
# false detections 61 / 36 to 56 / 31 on the tuning frames, 198 / 201 to 189 / 191 on six
# 16-frame sets; 0.75 or all the way, or from 0.5 pitches: worse; outside glare it helps nothing
GLARE_NEAR_PX = 3
PULL_PITCHES = 0.35
PULL_MIN_PREDICTIONS = 2
PULL_SHARE = 0.5


def washed_out_taxels(
    color: np.ndarray, taxel_uv: np.ndarray, detected_uv: np.ndarray, pitch_px: float
) -> np.ndarray:
    """Lattice points among the taxel detections ``taxel_uv`` (T, 2) pixels, predicted along
    ``MIN_DIRECTIONS`` lines, that ``color`` (H, W, 3) uint8 shows washed out to white and no
    detection of ``detected_uv`` (M, 2) (taxels and thermal pads) lies within
    ``glare.CLEAR_PITCHES`` of; ``pitch_px`` the pad pitch in pixels at the skin's distance.

    Returns (N, 2) float64 pixels (OpenCV convention), each the mean of the predictions that
    agree on it. Nothing found: an array of shape (0, 2)."""
    _check(color, pitch_px)
    radius = PAD_RADIUS_PITCHES * pitch_px

    def washed_out(predicted: np.ndarray) -> np.ndarray:
        # the image's maps only when there are predictions to test (most frames have few)
        least, brightest = least_and_brightest(color)
        share = pad_square_share(brightest >= SATURATED_DN, radius)
        x, y = np.round(predicted).astype(int).T
        keep = share[y, x] >= MIN_SATURATED_SHARE
        if keep.any():
            keep[keep] = (
                core_mean(least.astype(np.float32), predicted[keep], 0.5 * radius)
                >= MIN_CORE_LEAST_DN
            )
        return keep

    return lattice_points(
        taxel_uv, detected_uv, pitch_px, color.shape[:2], MIN_DIRECTIONS, washed_out
    )


def lattice_points(
    taxel_uv: np.ndarray,
    detected_uv: np.ndarray,
    pitch_px: float,
    shape: tuple[int, int],
    min_directions: int,
    accept=None,
) -> np.ndarray:
    """Lattice points among ``taxel_uv`` (T, 2) pixels predicted along ``min_directions``
    lines, inside an image of ``shape`` (H, W), with no taxel (nor, after agreeing, any
    detection of ``detected_uv`` (M, 2)) within ``glare.CLEAR_PITCHES``; ``accept``, if given,
    keeps the predictions (P, 2) -> (P,) bool it returns True for. Returns (N, 2) float64."""
    from scipy.spatial import cKDTree

    nothing = np.zeros((0, 2))
    taxel_uv = np.asarray(taxel_uv, float).reshape(-1, 2)
    if len(taxel_uv) < 3:
        return nothing
    predicted, direction = lattice_predictions(taxel_uv, pitch_px)
    h, w = shape
    keep = cKDTree(taxel_uv).query(predicted)[0] > CLEAR_PITCHES * pitch_px
    keep &= (predicted[:, 0] >= 0) & (predicted[:, 1] >= 0)
    keep &= (predicted[:, 0] <= w - 1) & (predicted[:, 1] <= h - 1)
    predicted, direction = predicted[keep], direction[keep]
    if len(predicted) and accept is not None:
        keep = accept(predicted)
        predicted, direction = predicted[keep], direction[keep]
    if not len(predicted):
        return nothing
    points = agreed_points(predicted, direction, pitch_px, min_directions)
    # two agreed points closer than the "already found" radius are one pad: the first (from
    # the larger group) stays
    points = points[suppress_close(points, np.zeros(len(points)), CLEAR_PITCHES * pitch_px)]
    detected_uv = np.asarray(detected_uv, float).reshape(-1, 2)
    if len(points) and len(detected_uv):
        points = points[cKDTree(detected_uv).query(points)[0] > CLEAR_PITCHES * pitch_px]
    return points


def on_lattice(taxel_uv: np.ndarray, pitch_px: float) -> np.ndarray:
    """(T,) bool: which of ``taxel_uv`` (T, 2) pixels a line through two others predicts to
    within ``ON_LATTICE_PITCHES`` (a prediction never comes from the point itself: ``2B - A``
    and ``(A + C) / 2`` land away from A, B and C)."""
    from scipy.spatial import cKDTree

    taxel_uv = np.asarray(taxel_uv, float).reshape(-1, 2)
    if len(taxel_uv) < 3:
        return np.zeros(len(taxel_uv), bool)
    predicted, _ = lattice_predictions(taxel_uv, pitch_px)
    if not len(predicted):
        return np.zeros(len(taxel_uv), bool)
    return cKDTree(predicted).query(taxel_uv)[0] <= ON_LATTICE_PITCHES * pitch_px


def pulled_onto_lattice(color: np.ndarray, taxel_uv: np.ndarray, pitch_px: float) -> np.ndarray:
    """(T, 2) float64 pixels: ``taxel_uv`` (T, 2) with each detection under glare (a
    channel of ``color`` (H, W, 3) uint8 at ``SATURATED_DN`` within ``GLARE_NEAR_PX``) moved
    ``PULL_SHARE`` of the way to the median of the lattice predictions near it (at least
    ``PULL_MIN_PREDICTIONS`` within ``PULL_PITCHES``, all from the detections as given)."""
    import cv2
    from scipy.spatial import cKDTree

    _check(color, pitch_px)
    taxel_uv = np.asarray(taxel_uv, float).reshape(-1, 2)
    if len(taxel_uv) < 3:
        return taxel_uv.copy()
    _, brightest = least_and_brightest(color)
    side = 2 * GLARE_NEAR_PX + 1
    glare = cv2.dilate(
        (brightest >= SATURATED_DN).astype(np.uint8), np.ones((side, side), np.uint8)
    )
    h, w = glare.shape
    x = np.clip(np.round(taxel_uv[:, 0]).astype(int), 0, w - 1)
    y = np.clip(np.round(taxel_uv[:, 1]).astype(int), 0, h - 1)
    under_glare = np.flatnonzero(glare[y, x] > 0)
    predicted, _ = lattice_predictions(taxel_uv, pitch_px)
    pulled = taxel_uv.copy()
    if not len(under_glare) or not len(predicted):
        return pulled
    near = cKDTree(predicted).query_ball_point(taxel_uv[under_glare], PULL_PITCHES * pitch_px)
    for i, group in zip(under_glare, near, strict=True):
        if len(group) >= PULL_MIN_PREDICTIONS:
            target = np.median(predicted[group], axis=0)
            pulled[i] += PULL_SHARE * (target - taxel_uv[i])
    return pulled


def _check(color: np.ndarray, pitch_px: float) -> None:
    check_rgb(color)
    if pitch_px <= 0:
        raise ValueError(f"pitch_px must be positive, got {pitch_px}")


def lattice_predictions(taxel_uv: np.ndarray, pitch_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Every lattice point the taxels ``taxel_uv`` (T, 2) pixels predict: beyond each pair of
    neighbours, both ways, and between each pair two steps apart. Returns (P, 2) predicted
    pixels and (P, 2) the direction of the line each was predicted along."""
    from scipy.spatial import cKDTree

    tree = cKDTree(taxel_uv)
    low, high = (f * pitch_px for f in NEIGHBOUR_PITCHES)
    pairs = tree.query_pairs(high, output_type="ndarray").reshape(-1, 2)
    a, b = taxel_uv[pairs[:, 0]], taxel_uv[pairs[:, 1]]
    near = np.linalg.norm(b - a, axis=1) >= low
    a, b = a[near], b[near]
    wide = tree.query_pairs(2 * high, output_type="ndarray").reshape(-1, 2)
    nearest = tree.query(taxel_uv, k=2)[0][:, 1]
    c, e = taxel_uv[wide[:, 0]], taxel_uv[wide[:, 1]]
    half = np.linalg.norm(e - c, axis=1) / 2
    two_steps = (half >= low) & (
        half >= HALF_OF_NEAREST * np.maximum(nearest[wide[:, 0]], nearest[wide[:, 1]])
    )
    c, e = c[two_steps], e[two_steps]
    predicted = np.concatenate([2 * b - a, 2 * a - b, (c + e) / 2])
    direction = np.concatenate([b - a, a - b, e - c])
    return predicted, direction


def agreed_points(
    predicted: np.ndarray, direction: np.ndarray, pitch_px: float, min_directions: int
) -> np.ndarray:
    """(N, 2) means of the groups of ``predicted`` (P, 2) pixels within ``AGREE_PITCHES`` of
    each other that come along at least ``min_directions`` lines (``direction`` (P, 2))
    ``ANGLE_DEG`` apart; largest groups first, each prediction in one group."""
    from scipy.spatial import cKDTree

    angle = np.mod(np.arctan2(direction[:, 1], direction[:, 0]), np.pi)
    groups = cKDTree(predicted).query_ball_point(predicted, AGREE_PITCHES * pitch_px)
    used = np.zeros(len(predicted), bool)
    points = []
    apart = np.radians(ANGLE_DEG)
    for i in np.argsort([-len(g) for g in groups], kind="stable"):
        if used[i]:
            continue
        group = [j for j in groups[i] if not used[j]]
        lines: list[float] = []
        for t in np.sort(angle[group]):
            if all(min(abs(t - s), np.pi - abs(t - s)) > apart for s in lines):
                lines.append(t)
        if len(lines) >= min_directions:
            points.append(predicted[group].mean(axis=0))
            used[group] = True
    return np.array(points, float).reshape(-1, 2)
