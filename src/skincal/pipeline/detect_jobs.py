"""Detector jobs: make twin training data, train (with bootstrapping), detect, label photos."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from skincal.errors import SkincalError
from skincal.evaluate.detection import MATCH_PX, evaluate_frame, match
from skincal.fileio import atomic_write_bytes, atomic_write_text

if TYPE_CHECKING:
    from skincal.detect.dataset import Cutouts


def __getattr__(name):
    # TrainConfig lives with the training code, which imports torch; load it only when asked
    if name == "TrainConfig":
        from skincal.detect.training import TrainConfig

        return TrainConfig
    raise AttributeError(name)


# The detector is trained on these parts and styles; its benchmark uses the others.
TRAINING_PARTS = ("demo", "right_leg_lower", "left_leg_upper", "torso", "right_foot")
HELD_OUT_PARTS = ("left_leg_lower", "right_leg_upper", "left_forearm", "right_forearm")
# the skin looks (``synth.skin_looks``) training scenes take in turn, each drawn widely; the
# shipped weights saw the twin's own only
TWIN_LOOK = ("twin",)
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


def check_skin_looks(looks) -> None:
    """Raise naming ``--skin-looks`` unless ``looks`` is a non-empty list of known looks."""
    from skincal.synth.skin_looks import SKIN_LOOKS

    unknown = [name for name in looks if name not in SKIN_LOOKS]
    if not looks or unknown:
        raise SkincalError(
            f"unknown skin look(s) {', '.join(unknown) or '(none given)'}; looks: "
            + ", ".join(SKIN_LOOKS),
            field="--skin-looks",
        )


def make_twin_cutouts(
    out: Path,
    seed: int = 0,
    parts=TRAINING_PARTS,
    scenes: int = 4,
    views: int = 2,
    skin_looks=TWIN_LOOK,
    wide_looks: bool = True,
) -> dict:
    from skincal.pipeline.synth_jobs import synth_cutouts
    from skincal.synth.styles import TRAINING_STYLES

    return synth_cutouts(
        out,
        list(parts),
        scenes,
        views,
        [(1280, 720), (848, 480)],
        16,
        seed,
        list(TRAINING_STYLES),
        skin_looks=list(skin_looks),
        wide_looks=wide_looks,
    )


def _training_frames(seed: int, scenes: int, parts=TRAINING_PARTS, skin_looks=TWIN_LOOK):
    """(frame, truth frame, fx) of freshly rendered training-part scenes, two views each,
    taking ``skin_looks`` in turn (drawn widely)."""
    from skincal.synth.parts import load_part
    from skincal.synth.styles import TRAINING_STYLES
    from skincal.synth.twin import Variant, render_capture

    rng = np.random.default_rng(seed)
    for k in range(scenes):
        part = load_part(parts[k % len(parts)])
        style = TRAINING_STYLES[k % len(TRAINING_STYLES)]
        resolution = (1280, 720) if k % 3 else (848, 480)  # mostly the resolution used
        capture, truth, _ = render_capture(
            part,
            2,
            resolution,
            int(rng.integers(1 << 31)),
            style,
            Variant(remount_mm=0.5, remount_deg=1.0),
            skin_look=skin_looks[k % len(skin_looks)],
            wide_look=True,
        )
        for frame, truth_frame in zip(capture.frames, truth["frames"], strict=True):
            yield frame, truth_frame, capture.intrinsics.fx


def _cutout_set(images: list, labels: list, kind: str, size: int, offsets=None) -> Cutouts:
    from skincal.detect.dataset import Cutouts

    n = len(images)
    offset = None if offsets is None else np.array(offsets, np.float32).reshape(n, 2)
    return Cutouts(
        np.array(images, dtype=np.uint8).reshape(n, size, size, 3),
        np.array(labels, np.float32).reshape(n),
        np.zeros(n, np.float32),
        np.full(n, kind),
        np.full(n, "bootstrap"),
        np.full(n, "train"),
        offset,
    )


def hard_examples(
    detector, seed: int, scenes: int, parts=TRAINING_PARTS, size: int = 16, skin_looks=TWIN_LOOK
) -> tuple[Cutouts, Cutouts]:
    """(negatives, positives) on freshly rendered training scenes: the false detections, and
    the visible taxels (incidence <= 60 degrees) the detector missed, as cutouts."""
    from skincal.pipeline.synth_jobs import cutout

    negatives, positives = [], []
    for frame, truth_frame, fx in _training_frames(seed, scenes, parts, skin_looks):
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
        _cutout_set(negatives, [0.0] * len(negatives), "hard", size),
        _cutout_set(positives, [1.0] * len(positives), "missed", size),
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
    for frame, truth_frame, fx in _training_frames(seed, scenes, parts, skin_looks):
        found = detector.detect(frame.color, frame.depth, fx).of_kind("taxel")
        pitch = detector.pitch_px(frame.depth, fx, detector.gate_mask(frame.color, frame.depth))
        truth_uv = np.array([[v["u"], v["v"]] for v in truth_frame["visible"]]).reshape(-1, 2)
        patches, label, offset = context_examples(
            frame.color, found.uv, truth_uv, pitch, rng, shifted
        )
        images += list(patches)
        labels += label.tolist()
        offsets += list(offset)
    return _cutout_set(images, labels, "context", WINDOW, offsets)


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


def threshold_frames(seed: int, scenes: int = 4, skin_looks=TWIN_LOOK) -> list:
    """(frame, truth frame, fx) of freshly rendered training-part frames, one per scene, for
    choosing score thresholds; the scenes take ``skin_looks`` in turn (drawn widely)."""
    from skincal.synth.parts import load_part
    from skincal.synth.styles import TRAINING_STYLES
    from skincal.synth.twin import Variant, render_capture

    rng = np.random.default_rng(seed)
    frames = []
    for k in range(scenes):
        part = load_part(TRAINING_PARTS[1 + k % (len(TRAINING_PARTS) - 1)])
        capture, truth, _ = render_capture(
            part,
            1,
            (1280, 720),
            int(rng.integers(1 << 31)),
            TRAINING_STYLES[k % len(TRAINING_STYLES)],
            Variant(remount_mm=0.5, remount_deg=1.0),
            skin_look=skin_looks[k % len(skin_looks)],
            wide_look=True,
        )
        frames.append((capture.frames[0], truth["frames"][0], capture.intrinsics.fx))
    return frames


def choose_threshold(detector, frames) -> float:
    """The score threshold with the best F1 on ``frames`` (from ``threshold_frames``), on the
    scores alone: the stages with their own settings are off while choosing, as they were
    when the shipped weights were made: the neighbour rule (``detect.detector.among_taxels``),
    the clipped pads (``detect.glare``), the lattice's rules (``detect.lattice``), the centring
    on the dense pass's peaks (step 10) and the dense pass's sure candidates
    (``SURE_DENSE_SCORE``). (With the neighbour rule on, F1 on these frames was flat from 0.45
    to 0.6 for the weights before the `gloss` ones, and 0.45 turned a module in the
    calibration benchmark; docs/detector.md.)"""
    detector.neighbour_rule = False
    detector.clipped_pads = False
    detector.lattice_rules = False
    detector.peak_centring = False
    detector.sure_threshold = None
    detector.threshold = min(THRESHOLDS)
    totals = frame_scores(detector, frames)
    recall = totals[:, 0] / np.maximum(totals[:, 1], 1)
    precision = totals[:, 2] / np.maximum(totals[:, 3], 1)
    f1 = 2 * recall * precision / np.maximum(recall + precision, 1e-9)
    return float(THRESHOLDS[int(np.argmax(f1))])


THRESHOLDS = np.round(np.arange(0.3, 0.96, 0.05), 2)
THRESHOLD_SCENES = 8  # fresh training-part frames for thresholds and the choice of seed


def train_job(
    cutout_dirs: list[Path],
    out: Path,
    config,
    bootstrap_rounds: int = 1,
    bootstrap_scenes: int = 6,
    bootstrap_epochs: int = 4,
    progress=None,
    learn_gate: bool = False,
    gate_name: str = "thesis",
    mining_threshold: float = 0.5,
    mining_gate_name: str | None = None,
    verifier_scenes: int = 0,
    verifier_epochs: int = 20,
    dense_seeds: int = 1,
    skin_looks=TWIN_LOOK,
    mine_without_depth: bool = False,
) -> dict:
    """Train (``dense_seeds`` > 1: that many seeds, keeping the network whose candidates find
    most taxels on fresh frames), mine hard examples ``bootstrap_rounds`` times, retrain, and
    save weights with their colour gate and settings. Returns a summary (numbers for the note
    and docs). The scenes that mining, the verifier and the thresholds see take
    ``skin_looks`` in turn, as the cutouts' scenes should. ``mine_without_depth``: hard
    negatives are mined over the whole frame, not only where the depth gate lets the dense
    pass look (for weights meant for photos without depth, where nothing else confines it)."""
    from dataclasses import replace
    from functools import partial

    from skincal.detect.dataset import Cutouts, load_cutouts
    from skincal.detect.detector import TaxelDetector
    from skincal.detect.filters import GATES, ColorGate
    from skincal.detect.networks import VERIFIER_OUTPUTS
    from skincal.detect.training import evaluate, save_weights, train

    # the twin draws iCub triangles: the pitch the networks learn, that their pitch in
    # pixels is taken from
    pad_pitch_m = pad_pattern_of().pitch_m
    twin_detector = partial(TaxelDetector, pad_pitch_m=pad_pitch_m)
    data = Cutouts.concatenate([load_cutouts(d) for d in cutout_dirs])
    train_set = data.subset(data.split != "val")
    val_set = data.subset(data.split == "val")
    if gate_name not in GATES:
        raise SkincalError(f"unknown gate '{gate_name}' ({', '.join(GATES)})", field="--gate")
    gate = (
        ColorGate.learn(train_set.images[train_set.taxel > 0.5]) if learn_gate else GATES[gate_name]
    )
    if mining_gate_name is not None and mining_gate_name not in GATES:
        raise SkincalError(
            f"unknown gate '{mining_gate_name}' ({', '.join(GATES)})", field="--mining-gate"
        )
    # the region hard negatives are mined on (default: the gate itself)
    mining_gate = gate if mining_gate_name is None else GATES[mining_gate_name]
    summary = {
        "cutouts": len(data),
        "train": len(train_set),
        "val": len(val_set),
        "gate": gate.__dict__,
        "skin_looks": list(skin_looks),
        "mined_without_depth": mine_without_depth,
        "rounds": [],
    }
    frames = threshold_frames(config.seed + 2000, THRESHOLD_SCENES, skin_looks)
    if dense_seeds > 1:
        # networks trained on the same cutouts from other seeds differ by about a percent in
        # the taxels they find: keep the one whose candidates find most on fresh frames
        tried = []
        for k in range(dense_seeds):
            trial = train(
                train_set, val_set, replace(config, seed=config.seed + k), progress=progress
            )
            candidates = twin_detector(
                trial.network,
                config.network,
                threshold=CANDIDATE_THRESHOLD,
                gate=gate,
                neighbour_rule=False,
                clipped_pads=False,
                lattice_rules=False,
                peak_centring=False,
            )
            found, good = frame_scores(candidates, frames, [CANDIDATE_THRESHOLD])[0, :2]
            tried.append((found / max(good, 1), k, trial))
        summary["dense_seeds"] = {config.seed + k: recall for recall, k, _ in tried}
        _, best, result = max(tried, key=lambda t: (t[0], -t[1]))
        summary["dense_seed"] = config.seed + best
    else:
        result = train(train_set, val_set, config, progress=progress)
    for round_index in range(bootstrap_rounds):
        # mining and the verifier's candidates see every detection of the dense pass, and
        # only those: the stages that came after the shipped weights (steps 8 to 10: 8 and 9
        # would add clipped pads and lattice points to what is mined) stay off, so that the
        # recipe still makes them
        detector = twin_detector(
            result.network,
            config.network,
            threshold=mining_threshold,
            gate=mining_gate,
            use_depth_gate=not mine_without_depth,
            neighbour_rule=False,
            clipped_pads=False,
            lattice_rules=False,
            peak_centring=False,
        )
        hard, missed = hard_examples(
            detector,
            config.seed + 1000 + round_index,
            bootstrap_scenes,
            skin_looks=skin_looks,
        )
        summary["rounds"].append({"hard_negatives": len(hard), "missed_taxels": len(missed)})
        if len(hard) or len(missed):
            # hard examples are few next to the rest: repeat them so each round counts
            train_set = Cutouts.concatenate([train_set] + [hard, missed] * HARD_REPEAT)
            result = train(
                train_set,
                val_set,
                replace(config, epochs=bootstrap_epochs, seed=config.seed + round_index + 1),
                network=result.network,
                progress=progress,
            )
    verifier = None
    if verifier_scenes > 0:
        candidates = twin_detector(
            result.network,
            config.network,
            threshold=CANDIDATE_THRESHOLD,
            gate=gate,
            neighbour_rule=False,
            clipped_pads=False,
            lattice_rules=False,
            peak_centring=False,
        )
        context = verifier_cutouts(
            candidates, config.seed + 3000, verifier_scenes, skin_looks=skin_looks
        )
        wrong = context.subset(context.taxel < 0.5)
        summary["verifier"] = {"cutouts": len(context), "wrong_candidates": len(wrong)}
        # wrong candidates are about one in eight: repeat them so both classes count
        verifier = train(
            Cutouts.concatenate([context] + [wrong] * 2),
            None,
            replace(
                config,
                epochs=verifier_epochs,
                seed=config.seed + 3000,
                photometric=True,
                outputs=VERIFIER_OUTPUTS,
            ),
            progress=progress,
        )
    threshold = choose_threshold(
        twin_detector(
            result.network,
            config.network,
            gate=gate,
            verifier=None if verifier is None else verifier.network,
            candidate_threshold=DETECTION_CANDIDATE_THRESHOLD,
        ),
        frames,
    )
    summary["threshold"] = threshold
    loss, accuracy, confusion = evaluate(result.network, val_set) if len(val_set) else (0, 0, None)
    summary.update(
        {
            "val_loss": loss,
            "val_accuracy": accuracy,
            "confusion": None if confusion is None else confusion.tolist(),
        }
    )
    meta = {
        "color_gate": {"space": gate.space, "low": list(gate.low), "high": list(gate.high)},
        "threshold": threshold,
        "pad_pitch_m": pad_pitch_m,
        "summary": summary,
    }
    if verifier is not None:
        meta["candidate_threshold"] = DETECTION_CANDIDATE_THRESHOLD
        # for running the dense pass alone (benchmarks, --no-verifier)
        meta["threshold_without_verifier"] = choose_threshold(
            twin_detector(result.network, config.network, gate=gate), frames
        )
    save_weights(result, out, meta=meta, verifier=verifier)
    return summary


def _frames_of(inputs: list[Path]):
    """(name, colour, depth or None, fx or None) for capture folders, RealSense recordings
    and image files."""
    import cv2

    from skincal.capture.realsense import RECORDING_SUFFIXES, read_any

    for item in inputs:
        item = Path(item)
        if item.is_dir() or item.suffix.lower() in RECORDING_SUFFIXES:
            capture = read_any(item)
            for frame in capture.frames:
                yield frame.name, frame.color, frame.depth, capture.intrinsics.fx
        elif item.is_file():
            from skincal.capture.images import read_image

            bgr = read_image(item, cv2.IMREAD_COLOR)
            yield item.stem, bgr[:, :, ::-1].copy(), None, None
        else:
            raise SkincalError("no such capture folder or image", path=item)


def overlay(color: np.ndarray, detections) -> np.ndarray:
    import cv2

    image = np.ascontiguousarray(color[:, :, ::-1].copy())
    for (u, v), kind in zip(detections.uv, detections.kind, strict=True):
        colour = (60, 255, 60) if kind == "taxel" else (0, 140, 255)
        centre = (int(round(u * 4)), int(round(v * 4)))
        cv2.circle(image, centre, 12 if kind == "taxel" else 8, colour, 1, cv2.LINE_AA, shift=2)
    return image


DETECT_METHODS = ("network", "geometry")


def check_method(method: str) -> None:
    """Raise the user's error for a detector ``method`` not in ``DETECT_METHODS``."""
    if method not in DETECT_METHODS:
        raise SkincalError(
            f"unknown method '{method}' ({' or '.join(DETECT_METHODS)})", field="--method"
        )


def pad_pattern_of(ini: Path | None = None):
    """The ``detect.pattern.PadPattern`` of the modules of the layout ``ini`` (the most
    common known sensor type), or of the iCub triangle of 10 taxels without one."""
    from collections import Counter

    from skincal.detect.pattern import PadPattern
    from skincal.model.layout import read_layout
    from skincal.model.module_geometry import TRIANGLE_10PAD

    geometry = TRIANGLE_10PAD
    if ini is not None:
        modules = read_layout(ini).modules
        if not modules:
            raise SkincalError("the layout has no module of a known type", path=ini, field="type")
        name = Counter(m.sensor_type for m in modules).most_common(1)[0][0]
        geometry = next(m.geometry for m in modules if m.sensor_type == name)
    return PadPattern(geometry.pitch_m, geometry.taxel_radius_m)


def pattern_detections(color, depth, fx, pattern, pad_px: float | None = None):
    """``Detections`` from geometry alone (``detect.pattern.find_pads``): the pad radius in
    pixels from ``pad_px`` (a pad's diameter given by the user), else from the depth and
    focal length, else searched over ``PHOTO_RADIUS_RANGE_PX``."""
    from skincal.detect.detector import Detections
    from skincal.detect.filters import depth_gate
    from skincal.detect.pattern import find_pads

    radius_px = None
    radius_map = None
    if pad_px is not None:
        radius_px = pad_px / 2
    elif depth is not None and fx is not None and np.any(depth > 0):
        # the skin is the nearest strong surface; there, a pad's radius in pixels is known
        skin = depth_gate(depth)
        radius_map = np.where(skin, fx * pattern.radius_m / np.where(skin, depth, 1.0), 0.0)
    found = find_pads(color, pattern, radius_px, radius_map=radius_map)
    return Detections(
        found.uv, np.clip(found.likeness, 0.0, 1.0), np.full(len(found.uv), "taxel", dtype="<U7")
    )


class PatternDetector:
    """The geometry stage with a detector's call shape (``detect(color, depth, fx)``), for
    ``calibrate``: pads of ``pattern`` sized by ``pad_px``, the depth, or a search."""

    def __init__(self, pattern, pad_px: float | None = None):
        self.pattern = pattern
        self.pad_px = pad_px

    def detect(self, color, depth=None, fx=None):
        return pattern_detections(color, depth, fx, self.pattern, self.pad_px)


def adapted_frame_detections(seeding, capture, pattern, weights=None, progress=None):
    """``detect.detector.FrameDetections`` of the network fine-tuned on ``seeding``'s
    detections of every frame of ``capture`` (``detect.adapt``; ``pattern`` the part's pad
    pattern), for ``calibrate``."""
    from skincal.detect.detector import FrameDetections

    frames = [(f.name, f.color, f.depth, capture.intrinsics.fx) for f in capture.frames]
    found = [seeding.detect(color, depth, fx) for _, color, depth, fx in frames]
    return FrameDetections(
        [f.color for f in capture.frames],
        adapted_detections(frames, found, weights, pattern, progress),
    )


def detect_job(
    inputs: list[Path],
    out: Path,
    weights: Path | None = None,
    progress=None,
    method: str = "network",
    pad_px: float | None = None,
    ini: Path | None = None,
    adapt: bool = False,
) -> list[dict]:
    """``out/NNNNNN.csv`` (u,v,score,kind) and ``out/NNNNNN.png`` overlays per frame.

    ``method``: ``network`` (the trained detector, ``weights``) or ``geometry`` (pads as
    round blobs alike and on a lattice, ``detect.pattern``: no training, any look; the pad
    pattern from ``ini``'s modules, the pad size from ``pad_px``, the depth, or a search).
    With the network, ``pad_px`` (or the depth) sets the scale the frame is read at
    (``detect.scale``).
    ``adapt``: the method's pads are seeds on which the network (``weights``, dense pass) is
    fine-tuned to these frames' look (``detect.adapt``), and the adapted network detects."""

    from skincal.detect.detector import TaxelDetector

    check_method(method)
    if pad_px is not None and not (np.isfinite(pad_px) and 2 <= pad_px <= 200):
        raise SkincalError(f"pad size must be 2-200 px, got {pad_px}", field="--pad-px")
    pattern = pad_pattern_of(ini)
    # the depth's pitch in pixels is this skin's, whatever the networks learnt from
    detector = (
        TaxelDetector.load(weights, pad_pitch_m=pattern.pitch_m) if method == "network" else None
    )
    out = Path(out)
    frames = list(_frames_of(inputs))
    if not frames:
        raise SkincalError("no frames to detect in", field="CAPTURE")
    found_per_frame = []
    for index, (_, color, depth, fx) in enumerate(frames):
        if progress is not None:
            progress("detect taxels", index, len(frames))
        if method == "network":
            # a pad's diameter given: the pitch the network's frame is resampled from
            pitch_px = None if pad_px is None else pad_px / 2 / pattern.radius_pitches
            found_per_frame.append(detector.detect(color, depth, fx, pitch_px=pitch_px))
        else:
            found_per_frame.append(pattern_detections(color, depth, fx, pattern, pad_px))
    if adapt:
        found_per_frame = adapted_detections(frames, found_per_frame, weights, pattern, progress)
    return write_detections(out, frames, found_per_frame)


def write_detections(out: Path, frames, found_per_frame) -> list[dict]:
    """``out/NNNNNN.csv`` and ``out/NNNNNN.png`` per frame and ``out/summary.json``, published
    together (all or none); returns the summary's rows."""
    import cv2

    from skincal.fileio import published_together

    report = []
    with published_together(out):
        for index, ((name, color, _, _), found) in enumerate(
            zip(frames, found_per_frame, strict=True)
        ):
            buffer = io.StringIO()
            writer = csv.writer(buffer, lineterminator="\n")
            writer.writerow(["u", "v", "score", "kind"])
            for (u, v), s, k in zip(found.uv, found.score, found.kind, strict=True):
                writer.writerow([f"{u:.2f}", f"{v:.2f}", f"{s:.3f}", k])
            atomic_write_text(out / f"{index:06d}.csv", buffer.getvalue())
            _, png = cv2.imencode(".png", overlay(color, found))
            atomic_write_bytes(out / f"{index:06d}.png", png.tobytes())
            kinds = {kind: int((found.kind == kind).sum()) for kind in ("taxel", "thermal")}
            report.append({"frame": name, "taxels": kinds["taxel"], "thermal": kinds["thermal"]})
        atomic_write_text(out / "summary.json", json.dumps(report, indent=1))
    return report


def adapted_detections(frames, found_per_frame, weights, pattern, progress=None) -> list:
    """Detections of the network fine-tuned on ``found_per_frame``'s taxels as seeds
    (``pattern``: the part's ``detect.pattern.PadPattern``, for the pads' radius)."""
    from skincal.detect.adapt import AdaptFrame, adapt_network, adapted_detector, detect_adapted
    from skincal.detect.detector import TaxelDetector

    seeds = [
        AdaptFrame.from_seeds(color, found.of_kind("taxel").uv, pattern.radius_pitches)
        for (_, color, _, _), found in zip(frames, found_per_frame, strict=True)
    ]
    usable = [s for s in seeds if s is not None]
    if not usable:
        raise SkincalError("too few pads found in any frame to adapt on", field="--adapt")
    if progress is not None:
        progress("adapt the detector", 0, 1)
    base = TaxelDetector.load(weights, use_verifier=False)
    network, _ = adapt_network(base.network, usable)
    detector = adapted_detector(network)
    out = []
    for frame, found in zip(seeds, found_per_frame, strict=True):
        out.append(found if frame is None else detect_adapted(detector, frame))
    return out


def label_job(images: list[Path], out: Path, clicks: Path | None = None, size: int = 16) -> int:
    """Label photos: from a clicks CSV (headless), else in a window. Returns cutouts saved."""
    from skincal.detect.labelling import apply_clicks, label_interactively

    if clicks is not None:
        return apply_clicks(images, clicks, out, size)
    return label_interactively(images, out, size)
