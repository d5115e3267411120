"""Adapting the detector to the user's own skin, with no manual labels.

The geometry stage (``detect.pattern``) finds the pads it is sure of in any look; the network
(``detect.networks``), fine-tuned on those, then learns what the pads of *this* capture look
like and finds the rest, which geometry alone misses (dim modules, pads at grazing angles,
noise). The cutouts it is tuned on:

- positives: windows centred on the seed pads (jittered by a tenth of a pitch);
- negatives: windows half-way between neighbouring seed pads (between pads of the lattice),
  windows half a pitch off seed pads, and windows at least two pitches from every seed.

Images are resampled so that the pitch is ``NETWORK_PITCH_PX``, the scale the shipped
network was trained at; detections are mapped back. Labels projected from a finished
calibration can be seeds just as well (``seed_uv`` is any (N, 2) array of pad centres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.errors import SkincalError

# The pad pitch, in pixels, of the twin frames the shipped network learnt from (1280x720
# RealSense, fx about 930, skin at 0.3-0.5 m: 12-20 px)
NETWORK_PITCH_PX = 15.0
# Adapted detections count only this many pitches or less from a seed pad: the skin region
# the seeds show (a module is about 4 pitches across)
SKIN_PITCHES = 2.0
# ... and a pad the adapted network finds beyond the seeds is kept where the lattice predicts
# one, to within this many pitches (the lattice bends over a curved part)
LATTICE_SLACK = 0.25
# ... by this many lines at least (one line reaches past a module's edge into the gap)
LATTICE_LINES = 2
# At most this many cutouts are tuned on: 6 epochs of 8000 take about 8 s on 2 cores
MAX_CUTOUTS = 8000
WINDOW = 16
HALF = WINDOW // 2


@dataclass(frozen=True)
class AdaptFrame:
    """One image to adapt on: ``color`` (H, W, 3) uint8 RGB, ``seed_uv`` (N, 2) float64 pixel
    centres of pads believed right, ``pitch_px`` the pad pitch in pixels there."""

    color: np.ndarray
    seed_uv: np.ndarray
    pitch_px: float

    @property
    def scale(self) -> float:
        """Resampling factor to the network's pitch."""
        return NETWORK_PITCH_PX / self.pitch_px


def resampled(color: np.ndarray, scale: float) -> np.ndarray:
    """``color`` resized by ``scale`` (area averaging when shrinking)."""
    import cv2

    if abs(scale - 1.0) < 1e-3:
        return color
    interpolation = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    return cv2.resize(color, None, fx=scale, fy=scale, interpolation=interpolation)


def to_resampled(uv: np.ndarray, scale: float) -> np.ndarray:
    """Pixel coordinates (N, 2) in an image resized by ``scale`` (OpenCV's pixel centres)."""
    return (uv + 0.5) * scale - 0.5


def _windows(image: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """16 x 16 windows centred (to the nearest pixel) on ``uv`` (N, 2), and which fitted."""
    h, w = image.shape[:2]
    # a window with top-left (x, y) is centred at (x + 7.5, y + 7.5)
    x = np.round(uv[:, 0] - (WINDOW - 1) / 2).astype(int)
    y = np.round(uv[:, 1] - (WINDOW - 1) / 2).astype(int)
    inside = (x >= 0) & (y >= 0) & (x + WINDOW <= w) & (y + WINDOW <= h)
    crops = [
        image[b : b + WINDOW, a : a + WINDOW] for a, b in zip(x[inside], y[inside], strict=True)
    ]
    stack = np.stack(crops) if crops else np.zeros((0, WINDOW, WINDOW, 3), np.uint8)
    return stack, inside


def adaptation_cutouts(frames: list[AdaptFrame], seed: int = 0):
    """``detect.dataset.Cutouts`` for fine-tuning on ``frames`` (see the module's text)."""
    from scipy.spatial import cKDTree

    from skincal.detect.dataset import Cutouts

    rng = np.random.default_rng(seed)
    images, labels = [], []
    for frame in frames:
        if len(frame.seed_uv) < 3:
            continue
        image = resampled(frame.color, frame.scale)
        seeds = to_resampled(np.asarray(frame.seed_uv, float), frame.scale)
        pitch = NETWORK_PITCH_PX
        tree = cKDTree(seeds)
        positives = np.concatenate(
            [seeds + rng.normal(0, 0.1 * pitch, seeds.shape) for _ in range(4)]
        )
        pairs = tree.query_pairs(1.4 * pitch, output_type="ndarray")
        between = (seeds[pairs[:, 0]] + seeds[pairs[:, 1]]) / 2 if len(pairs) else seeds[:0]
        angle = rng.uniform(0, 2 * np.pi, len(seeds) * 2)
        off = np.repeat(seeds, 2, axis=0) + 0.5 * pitch * np.c_[np.cos(angle), np.sin(angle)]
        # off pads: no seed within a third of a pitch of it
        off = off[tree.query(off)[0] > pitch / 3]
        h, w = image.shape[:2]
        far = rng.uniform([0, 0], [w, h], (6 * len(seeds), 2))
        far = far[tree.query(far)[0] > 2 * pitch]
        for points, label in ((positives, 1.0), (between, 0.0), (off, 0.0), (far, 0.0)):
            crops, _ = _windows(image, points)
            images.append(crops)
            labels.append(np.full(len(crops), label, np.float32))
    if not images or not sum(len(i) for i in images):
        raise SkincalError("too few pads found to adapt the detector on", field="seeds")
    stacked = np.concatenate(images)
    taxel = np.concatenate(labels)
    if len(stacked) > MAX_CUTOUTS:
        # the time to adapt stays bounded however many frames or pads there are
        pick = np.sort(rng.choice(len(stacked), MAX_CUTOUTS, replace=False))
        stacked, taxel = stacked[pick], taxel[pick]
    n = len(stacked)
    return Cutouts(
        stacked,
        taxel,
        np.zeros(n, np.float32),
        np.where(taxel > 0.5, "taxel", "other"),
        np.full(n, "adapt"),
        np.full(n, "train"),
    )


def adapt_network(
    network, frames: list[AdaptFrame], epochs: int = 6, seed: int = 0, mining_rounds: int = 1
):
    """A copy of ``network`` (the dense pass's classifier) fine-tuned on ``frames``, then
    ``mining_rounds`` times more with its own detections off the skin the seeds show as
    further negatives; and the last ``detect.training.TrainResult``."""
    import copy

    from skincal.detect.dataset import Cutouts
    from skincal.detect.training import TrainConfig, train

    cutouts = adaptation_cutouts(frames, seed)
    config = TrainConfig(
        network="cnn4", epochs=epochs, batch=64, lr=3e-4, optimizer="adam", seed=seed
    )
    result = train(cutouts, None, config, network=copy.deepcopy(network))
    for round_ in range(mining_rounds):
        detector = adapted_detector(result.network)
        hard = []
        for frame in frames:
            image = resampled(frame.color, frame.scale)
            found = detector.detect(np.ascontiguousarray(image), pitch_px=NETWORK_PITCH_PX)
            seeds = to_resampled(np.asarray(frame.seed_uv, float), frame.scale)
            off = ~near_seeds(found.uv, seeds, NETWORK_PITCH_PX)
            crops, _ = _windows(image, found.uv[off])
            hard.append(crops)
        hard = np.concatenate(hard) if hard else np.zeros((0, WINDOW, WINDOW, 3), np.uint8)
        if not len(hard):
            break
        n = len(hard)
        negatives = Cutouts(
            hard,
            np.zeros(n, np.float32),
            np.zeros(n, np.float32),
            np.full(n, "other"),
            np.full(n, "adapt"),
            np.full(n, "train"),
        )
        config = TrainConfig(
            network="cnn4",
            epochs=max(2, epochs // 2),
            batch=64,
            lr=1.5e-4,
            optimizer="adam",
            seed=seed + round_ + 1,
        )
        result = train(Cutouts.concatenate([cutouts, negatives]), None, config, result.network)
    return result.network, result


def adapted_detector(network, threshold: float = 0.5):
    """A ``TaxelDetector`` of an adapted network alone: no colour gate (the look is the
    capture's own), none of the twin-tuned steps (verifier, glare, lattice rules)."""
    from skincal.detect.detector import TaxelDetector

    return TaxelDetector(
        network,
        gate=None,
        threshold=threshold,
        region_filter=False,
        clipped_pads=False,
        lattice_rules=False,
        peak_centring=False,
    )


def near_seeds(uv: np.ndarray, seed_uv: np.ndarray, pitch_px: float) -> np.ndarray:
    """(N,) bool: points of ``uv`` within ``SKIN_PITCHES`` pitches of a seed pad: the skin,
    as the seeds show it."""
    if not len(uv) or not len(seed_uv):
        return np.zeros(len(uv), bool)
    from scipy.spatial import cKDTree

    return cKDTree(seed_uv).query(uv)[0] <= SKIN_PITCHES * pitch_px


def grown_on_lattice(
    seed_uv: np.ndarray, found_uv: np.ndarray, pitch_px: float, rounds: int = 3
) -> np.ndarray:
    """(M, 2): ``seed_uv`` (N, 2) and the points of ``found_uv`` that lie where the lattice of
    the pads kept so far predicts a pad (one step on from two neighbours along their line,
    ``2 b - a``, within ``LATTICE_SLACK`` pitches, by ``LATTICE_LINES`` lines), grown
    ``rounds`` times: a pad the network found counts only where the lattice has room for
    it."""
    from scipy.spatial import cKDTree

    kept = np.asarray(seed_uv, float).reshape(-1, 2)
    left = np.asarray(found_uv, float).reshape(-1, 2)
    if len(kept):
        left = left[cKDTree(kept).query(left)[0] > 0.5 * pitch_px] if len(left) else left
    for _ in range(rounds):
        if len(kept) < 2 or not len(left):
            break
        pairs = cKDTree(kept).query_pairs(1.4 * pitch_px, output_type="ndarray")
        if not len(pairs):
            break
        a, b = kept[pairs[:, 0]], kept[pairs[:, 1]]
        predicted = np.r_[2 * b - a, 2 * a - b]
        lines = cKDTree(predicted).query_ball_point(
            left, LATTICE_SLACK * pitch_px, return_length=True
        )
        near = np.asarray(lines) >= LATTICE_LINES
        if not near.any():
            break
        from skincal.detect.peaks import suppress_close

        new = left[near]
        new = new[suppress_close(new, np.ones(len(new)), 0.5 * pitch_px)]
        kept = np.r_[kept, new]
        left = left[~near]
    return kept


def detect_adapted(detector, frame: AdaptFrame, grow: bool = False):
    """``detector.detect`` on ``frame.color`` resampled to the network's pitch, mapped back,
    kept on the skin the seeds show (``near_seeds``), of the seeds' colour (as
    ``detect.pattern.colour_like_most`` judges it, with the seeds as the reference), centred
    on their rings and with rings like the seeds' (``detect.pattern.radial_profiles``); with
    ``grow``, only where the seeds' lattice has room (``grown_on_lattice``), else all of
    them with the seeds no detection lies near."""
    from skincal.detect.detector import Detections
    from skincal.detect.pattern import colour_like_reference, pad_chroma

    found = detector.detect(
        np.ascontiguousarray(resampled(frame.color, frame.scale)), pitch_px=NETWORK_PITCH_PX
    )
    uv = (found.uv + 0.5) / frame.scale - 0.5
    keep = near_seeds(uv, frame.seed_uv, frame.pitch_px)
    radius = 0.342 * frame.pitch_px
    reference = pad_chroma(frame.color, frame.seed_uv, radius)
    keep[keep] = colour_like_reference(pad_chroma(frame.color, uv[keep], radius), reference)
    keep &= found.kind == "taxel"
    import cv2

    from skincal.detect.pattern import MIN_LIKENESS, centred_on_rings, radial_profiles

    gray = cv2.cvtColor(np.ascontiguousarray(frame.color), cv2.COLOR_RGB2GRAY)
    gray = gray.astype(np.float32) / 255
    uv[keep] = centred_on_rings(gray, uv[keep], radius)
    # and shaped like the seeds: their rings as the seeds' typical pad's (a plain stretch of
    # board, or a spot half a pitch off a pad, is not)
    typical = radial_profiles(gray, np.asarray(frame.seed_uv, float), radius).mean(axis=0)
    if np.linalg.norm(typical) > 1e-9:
        typical /= np.linalg.norm(typical)
        keep[keep] = radial_profiles(gray, uv[keep], radius) @ typical >= MIN_LIKENESS
    if grow:
        pads = grown_on_lattice(frame.seed_uv, uv[keep], frame.pitch_px)
    else:
        from scipy.spatial import cKDTree

        seeds = np.asarray(frame.seed_uv, float).reshape(-1, 2)
        alone = seeds
        if keep.any() and len(seeds):
            alone = seeds[cKDTree(uv[keep]).query(seeds)[0] > 0.5 * frame.pitch_px]
        return Detections(
            np.r_[uv[keep], alone],
            np.r_[found.score[keep], np.ones(len(alone))],
            np.full(int(keep.sum()) + len(alone), "taxel", dtype="<U7"),
        )
    # the seeds keep their place; the pads grown from them keep the network's score
    score = np.ones(len(pads))
    if len(pads) > len(frame.seed_uv):
        from scipy.spatial import cKDTree

        index = cKDTree(uv[keep]).query(pads[len(frame.seed_uv) :])[1]
        score[len(frame.seed_uv) :] = found.score[keep][index]
    return Detections(pads, score, np.full(len(pads), "taxel", dtype="<U7"))
