"""Adapting the detector to the user's own skin, with no manual labels.

The geometry stage (``detect.pattern``) finds the pads it is sure of in any look; the network
(``detect.networks``), fine-tuned on those, then learns what the pads of *this* capture look
like and finds the rest, which geometry alone misses (dim modules, pads at grazing angles,
noise). The cutouts it is tuned on:

- positives: windows centred on the seed pads (jittered by a tenth of a pitch);
- negatives: windows half-way between neighbouring seed pads (between pads of the lattice),
  windows half a pitch off seed pads, and windows at least two pitches from every seed
  that do not look like a seed (``like_the_seeds``); then the network's own detections
  that do not look like a seed (hard negatives).

Images are resampled so that the pitch is ``NETWORK_PITCH_PX`` (``detect.scale``), the scale
the shipped network was trained at; detections are mapped back. Labels projected from a finished
calibration can be seeds just as well (``seed_uv`` is any (N, 2) array of pad centres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.detect.scale import NETWORK_PITCH_PX, from_resampled, resampled, to_resampled
from skincal.errors import SkincalError

# Adapted detections count only this many pitches or less from a seed pad: the skin region
# the seeds show (a module is about 4 pitches across)
SKIN_PITCHES = 2.0
# ... or of the pads kept so, this many times over: the skin grows from the seeds onto
# modules the seeds missed, through pads the adapted network finds
GROWTH_ROUNDS = 4
# At most this many cutouts are tuned on: 6 epochs of 8000 take about 8 s on 2 cores
MAX_CUTOUTS = 8000
WINDOW = 16


@dataclass(frozen=True)
class AdaptFrame:
    """One image to adapt on: ``color`` (H, W, 3) uint8 RGB, ``seed_uv`` (N, 2) float64 pixel
    centres of pads believed right, ``pitch_px`` the pad pitch and ``radius_px`` a pad's
    radius in pixels there (the part's pad pattern, from its caller). ``resample``: tuned
    and run at the network's pitch (``NETWORK_PITCH_PX``); else at the image's own scale
    (for weights that are then run as any weights file is)."""

    color: np.ndarray
    seed_uv: np.ndarray
    pitch_px: float
    radius_px: float
    resample: bool = True

    @classmethod
    def from_seeds(
        cls, color: np.ndarray, seed_uv: np.ndarray, radius_pitches: float, resample: bool = True
    ):
        """An ``AdaptFrame`` whose pitch is the seeds' median distance to their nearest other
        seed (at least 3 seeds), ``radius_pitches`` the part's pad radius over its pitch;
        None with fewer seeds."""
        seed_uv = np.asarray(seed_uv, float).reshape(-1, 2)
        if len(seed_uv) < 3:
            return None
        from scipy.spatial import cKDTree

        pitch = float(np.median(cKDTree(seed_uv).query(seed_uv, k=2)[0][:, 1]))
        return cls(color, seed_uv, pitch, radius_pitches * pitch, resample)

    @property
    def scale(self) -> float:
        """Resampling factor to the network's pitch (1 without ``resample``)."""
        return NETWORK_PITCH_PX / self.pitch_px if self.resample else 1.0

    @property
    def tuned_pitch_px(self) -> float:
        """The pitch in the image the network is tuned and run on."""
        return self.pitch_px * self.scale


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

    rng = np.random.default_rng(seed)
    images, labels = [], []
    for frame in frames:
        if len(frame.seed_uv) < 3:
            continue
        image = resampled(frame.color, frame.scale)
        seeds = to_resampled(np.asarray(frame.seed_uv, float), frame.scale)
        pitch = frame.tuned_pitch_px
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
        # a far window that looks like a seed may be a pad of a module the seeds missed
        if len(far):
            far = far[~like_the_seeds(frame, from_resampled(far, frame.scale))[1]]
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
    return _cutouts(stacked, taxel)


def _cutouts(images: np.ndarray, taxel: np.ndarray):
    """``detect.dataset.Cutouts`` of ``images`` (N, 16, 16, 3) labelled ``taxel`` (N,) 0/1."""
    from skincal.detect.dataset import Cutouts

    n = len(images)
    return Cutouts(
        images,
        np.asarray(taxel, np.float32),
        np.zeros(n, np.float32),
        np.where(np.asarray(taxel) > 0.5, "taxel", "other"),
        np.full(n, "adapt"),
        np.full(n, "train"),
    )


def adapt_network(
    network, frames: list[AdaptFrame], epochs: int = 6, seed: int = 0, mining_rounds: int = 1
):
    """A copy of ``network`` (the dense pass's classifier) fine-tuned on ``frames``, then
    ``mining_rounds`` times more with its own detections unlike the seeds
    (``like_the_seeds``) as further negatives; and the last ``detect.training.TrainResult``."""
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
            found = detector.detect(
                np.ascontiguousarray(image), pitch_px=frame.tuned_pitch_px, rescale=False
            )
            # unlike the seeds in colour or rings: not pads, wherever they are (a detection
            # far from the seeds may be a pad of a module the seeds missed)
            _, alike = like_the_seeds(frame, from_resampled(found.uv, frame.scale))
            crops, _ = _windows(image, found.uv[~alike])
            hard.append(crops)
        hard = np.concatenate(hard) if hard else np.zeros((0, WINDOW, WINDOW, 3), np.uint8)
        if not len(hard):
            break
        negatives = _cutouts(hard, np.zeros(len(hard)))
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


def adapted_detector(network, threshold: float = 0.5, pad_pitch_m: float | None = None):
    """A ``TaxelDetector`` of an adapted network alone: no colour gate (the look is the
    capture's own), none of the twin-tuned steps (verifier, glare, lattice rules).
    ``pad_pitch_m``: the skin's pad pitch, for the pitch in pixels from depth (the adaptation
    itself gives every frame's pitch in pixels)."""
    from skincal.detect.detector import DetectorSettings, TaxelDetector

    settings = DetectorSettings(gate=None, threshold=threshold, pad_pitch_m=pad_pitch_m)
    # the neighbour rule stays (skin of any look is a sheet of pads)
    settings = settings.scores_alone(region_filter=False, neighbour_rule=True)
    return TaxelDetector(network, settings=settings)


def near_seeds(uv: np.ndarray, seed_uv: np.ndarray, pitch_px: float) -> np.ndarray:
    """(N,) bool: points of ``uv`` within ``SKIN_PITCHES`` pitches of a seed pad: the skin,
    as the seeds show it."""
    if not len(uv) or not len(seed_uv):
        return np.zeros(len(uv), bool)
    from scipy.spatial import cKDTree

    return cKDTree(seed_uv).query(uv)[0] <= SKIN_PITCHES * pitch_px


def like_the_seeds(frame: AdaptFrame, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``uv`` (N, 2) pixels of ``frame`` centred on their rings (``detect.pattern``), and
    (N,) bool: which are of the seeds' colour (``colour_like_reference``) and have rings like
    the seeds' typical pad (``radial_profiles``, ``MIN_LIKENESS``): a plain stretch of board,
    a spot half a pitch off a pad, or clutter of another colour is not."""
    import cv2

    from skincal.detect.pattern import (
        MIN_LIKENESS,
        centred_on_rings,
        colour_like_reference,
        pad_chroma,
        radial_profiles,
    )

    seeds = np.asarray(frame.seed_uv, float).reshape(-1, 2)
    radius = frame.radius_px
    gray = cv2.cvtColor(np.ascontiguousarray(frame.color), cv2.COLOR_RGB2GRAY)
    gray = gray.astype(np.float32) / 255
    uv = centred_on_rings(gray, np.asarray(uv, float).reshape(-1, 2), radius)
    reference = pad_chroma(frame.color, seeds, radius)
    alike = colour_like_reference(pad_chroma(frame.color, uv, radius), reference)
    typical = radial_profiles(gray, seeds, radius).mean(axis=0)
    if np.linalg.norm(typical) > 1e-9:
        typical /= np.linalg.norm(typical)
        alike &= radial_profiles(gray, uv, radius) @ typical >= MIN_LIKENESS
    return uv, alike


def detect_adapted(detector, frame: AdaptFrame, module_pads: np.ndarray | None = None):
    """(``detect.detector.Detections``) ``detector.detect`` on ``frame.color`` resampled to
    the network's pitch, mapped back, each centred on its rings; kept where it is of the
    seeds' colour (``detect.pattern.colour_like_reference``), has rings like the seeds'
    (``detect.pattern.radial_profiles``) and lies on the skin: within ``SKIN_PITCHES`` of a
    seed, or of a pad kept so before it (the skin grows from the seeds, ``GROWTH_ROUNDS``
    times). With ``module_pads`` (K, 2), the taxels of the part's module in pitches, a
    detection must also lie on a place of a module placed over the seeds
    (``detect.module_fit.on_module_places``): the skin's pads are its modules' places, a
    shell's edge two pitches from a seed is not. Every seed is kept, and the detections that
    are not a seed's pad (half a pitch or more from every seed) are added to them."""
    from scipy.spatial import cKDTree

    from skincal.detect.detector import Detections

    found = detector.detect(
        np.ascontiguousarray(resampled(frame.color, frame.scale)),
        pitch_px=frame.tuned_pitch_px,
        rescale=False,
    ).of_kind("taxel")
    seeds = np.asarray(frame.seed_uv, float).reshape(-1, 2)
    uv, alike = like_the_seeds(frame, from_resampled(found.uv, frame.scale))
    if module_pads is not None:
        from skincal.detect.module_fit import on_module_places

        alike &= on_module_places(uv, seeds, frame.pitch_px, module_pads)
    keep = np.zeros(len(uv), bool)
    for _ in range(GROWTH_ROUNDS):
        skin = np.r_[seeds, uv[keep]]
        grown = alike & near_seeds(uv, skin, frame.pitch_px)
        if (grown == keep).all():
            break
        keep = grown
    # where a seed and a detection are the same pad, the seed's centre stands: geometry's
    # pads are centred on their outlines, the network's on their rings (on the twin's copper
    # right lower leg, seed 5500003, the adapted calibration read 0.66 mm where its seeds
    # alone read 0.29 mm)
    if keep.any() and len(seeds):
        keep &= cKDTree(seeds).query(uv)[0] > 0.5 * frame.pitch_px
    return Detections(
        np.r_[uv[keep], seeds],
        np.r_[found.score[keep], np.ones(len(seeds))],
        np.full(int(keep.sum()) + len(seeds), "taxel", dtype="<U7"),
    )
