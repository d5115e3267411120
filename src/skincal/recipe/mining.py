"""Mining the twin for what the networks get wrong: hard negatives, missed taxels, the
verifier's labelled candidates, and the score threshold with the best F1."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from skincal.evaluate.detection import MATCH_PX, evaluate_frame, match
from skincal.recipe.cutouts import TRAINING_PARTS, TWIN_LOOK, cutout, cutout_set, training_frames

if TYPE_CHECKING:
    from skincal.detect.dataset import Cutouts


HARD_REPEAT = 3


# the dense pass's peak threshold for the candidates a verifier is trained on, and that the
# choice of the dense pass's seed counts: low, so that the verifier sees nearly every taxel
# (recall of the candidates ~99 % on training-part frames)
CANDIDATE_THRESHOLD = 0.3


# ... and when the trained verifier (with offsets) rescores them: lower still, because it moves
# a weak, off-centre peak onto its pad (on training-part frames 0.2 found 0.2-0.3 % more
# taxels than 0.3 at the same precision)
DETECTION_CANDIDATE_THRESHOLD = 0.2


# the verifier's shifted training copies (``verifier_cutouts``): up to this many pad pitches
# from a taxel, counted as on it within this many pixels
SHIFT_PITCHES = 0.45


MATCH_SHIFTED_PX = 2.5


THRESHOLDS = np.round(np.arange(0.3, 0.96, 0.05), 2)


THRESHOLD_SCENES = 8  # fresh training-part frames for thresholds and the choice of seed


def hard_examples(
    detector, seed: int, scenes: int, parts=TRAINING_PARTS, size: int = 16, skin_looks=TWIN_LOOK
) -> tuple[Cutouts, Cutouts]:
    """(negatives, positives) on freshly rendered training scenes: the false detections, and
    the visible taxels (incidence <= 60 degrees) the detector missed, as cutouts."""
    negatives, positives = [], []
    for frame, truth_frame, fx in training_frames(seed, scenes, parts, skin_looks):
        found = detector.detect(frame.color, frame.depth, fx).of_kind("taxel")
        truth_uv = np.array([[v["u"], v["v"]] for v in truth_frame["visible"]]).reshape(-1, 2)
        matched = match(found.uv, truth_uv)
        for i in np.setdiff1d(np.arange(len(found)), matched[:, 0].astype(int)):
            negatives.append(cutout(frame.color, *found.uv[i], size))
        good = np.array([v["incidence_deg"] <= 60 for v in truth_frame["visible"]], bool)
        for j in np.setdiff1d(np.flatnonzero(good), matched[:, 1].astype(int)):
            positives.append(cutout(frame.color, *truth_uv[j], size))
    negatives = [p for p in negatives if p is not None]
    positives = [p for p in positives if p is not None]
    return (
        cutout_set(negatives, [0.0] * len(negatives), "hard", size),
        cutout_set(positives, [1.0] * len(positives), "missed", size),
    )


def verifier_cutouts(
    detector,
    seed: int,
    scenes: int,
    parts=TRAINING_PARTS,
    shifted: bool = True,
    skin_looks=TWIN_LOOK,
) -> Cutouts:
    """The neighbourhoods (``detect.verify.context_cutouts``) of the dense pass's candidates
    on freshly rendered training scenes, labelled by the truth: 1 where a candidate matches a
    visible taxel, else 0, and the offset to the nearest visible taxel in pad pitches where one
    lies within ``verify.MAX_OFFSET_PITCHES`` (else NaN).

    ``shifted``: every candidate near a taxel also gets a copy moved to a random point up to
    ``SHIFT_PITCHES`` from that taxel, labelled 1 within ``MATCH_SHIFTED_PX``, 0 beyond
    ``MATCH_PX`` + 1 px and NaN (offset only) between, so that offsets are learnt from every
    side of a pad and the score where a moved candidate lands is trained too."""
    from skincal.detect.networks import WINDOW

    rng = np.random.default_rng(seed)
    images, labels, offsets = [], [], []
    for frame, truth_frame, fx in training_frames(seed, scenes, parts, skin_looks):
        found = detector.detect(frame.color, frame.depth, fx).of_kind("taxel")
        pitch = detector.pitch_px(frame.depth, fx, detector.gate_mask(frame.color, frame.depth))
        truth_uv = np.array([[v["u"], v["v"]] for v in truth_frame["visible"]]).reshape(-1, 2)
        patches, label, offset = context_examples(
            frame.color, found.uv, truth_uv, pitch, rng, shifted
        )
        images += list(patches)
        labels += label.tolist()
        offsets += list(offset)
    return cutout_set(images, labels, "context", WINDOW, offsets)


def context_examples(color, found_uv, truth_uv, pitch, rng, shifted: bool = True):
    """The verifier's examples of one frame (``verifier_cutouts``): the context cutouts of
    the candidates ``found_uv`` (N, 2) and, with ``shifted``, of copies moved around the
    pads ``truth_uv`` (M, 2) they are near; (images (K, 16, 16, 3), labels (K,), offsets
    (K, 2) in pitches or NaN)."""
    from scipy.spatial import cKDTree

    from skincal.detect.verify import MAX_OFFSET_PITCHES, context_cutouts

    found_uv = np.asarray(found_uv, float).reshape(-1, 2)
    label = np.zeros(len(found_uv))
    label[match(found_uv, truth_uv)[:, 0].astype(int)] = 1.0
    offset = np.full((len(found_uv), 2), np.nan)
    points = [found_uv]
    if len(found_uv) and len(truth_uv):
        distance, nearest = cKDTree(truth_uv).query(found_uv)
        near = distance < MAX_OFFSET_PITCHES * pitch
        offset[near] = (truth_uv[nearest[near]] - found_uv[near]) / pitch
        if shifted and near.any():
            centre = truth_uv[nearest[near]]
            angle = rng.uniform(0, 2 * np.pi, len(centre))
            radius = SHIFT_PITCHES * pitch * np.sqrt(rng.uniform(0, 1, len(centre)))
            moved = centre + radius[:, None] * np.c_[np.cos(angle), np.sin(angle)]
            points.append(moved)
            label = np.r_[
                label,
                np.where(
                    radius < MATCH_SHIFTED_PX, 1.0, np.where(radius > MATCH_PX + 1, 0, np.nan)
                ),
            ]
            offset = np.r_[offset, (centre - moved) / pitch]
    patches, inside = context_cutouts(color, np.concatenate(points), pitch)
    return patches, label[inside], offset[inside]


def frame_scores(detector, frames, thresholds=None) -> np.ndarray:
    """(K, 4) per threshold (default THRESHOLDS): matched-good, good, matched-any, detections."""
    thresholds = THRESHOLDS if thresholds is None else thresholds
    totals = np.zeros((len(thresholds), 4))
    for frame, seen, fx in frames:
        found = detector.detect(frame.color, frame.depth, fx).of_kind("taxel")
        for k, t in enumerate(thresholds):
            totals[k] += evaluate_frame(found.uv[found.score > t], seen)[:4]
    return totals


def choose_threshold(detector, frames) -> float:
    """The score threshold with the best F1 on ``frames`` (from ``threshold_frames``), on the
    scores alone: the stages with their own settings are off while choosing, as they were
    when the shipped weights were made: the neighbour rule (``detect.detector.among_taxels``),
    the clipped pads (``detect.glare``), the lattice's rules (``detect.lattice``), the centring
    on the dense pass's peaks (step 10) and the dense pass's sure candidates
    (``SURE_DENSE_SCORE``). (With the neighbour rule on, F1 on these frames was flat from 0.45
    to 0.6 for the weights before the `gloss` ones, and 0.45 turned a module in the
    calibration benchmark; docs/detector.md.)"""
    detector.settings = detector.settings.scores_alone(
        sure_threshold=None, threshold=min(THRESHOLDS)
    )
    totals = frame_scores(detector, frames)
    recall = totals[:, 0] / np.maximum(totals[:, 1], 1)
    precision = totals[:, 2] / np.maximum(totals[:, 3], 1)
    f1 = 2 * recall * precision / np.maximum(recall + precision, 1e-9)
    return float(THRESHOLDS[int(np.argmax(f1))])
