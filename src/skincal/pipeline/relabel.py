"""Relabelling a capture from its own calibration, and the network fine-tuned on those labels.

A finished calibration knows where every taxel it placed (measured in some view, or filled
from the layout) is in the link frame, and where each view's camera was. Projected back into
the views (``recon.project``), those are labels of this capture's own skin, with no manual
work: also of the pads the first detector missed in a view. The network fine-tuned on them
(``detect.adapt``) detects again, and the part is calibrated a second time from its
detections (the labels never come back as measurements).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skincal.errors import CaptureError, SkincalError

# a second pass is worth its time when the first detector missed this share of the pads
# that the calibration says its views show
RELABEL_MISSED_SHARE = 0.05
# a label counts as detected within this share of the pitch of a detection
MATCH_PITCHES = 1.0 / 3.0
# labels this close to the image border have no full window around them
BORDER_PX = 8.0


def view_poses(calibration) -> list[np.ndarray | None]:
    """``T_link_cam`` (4, 4) of each frame the calibration registered (None: left out)."""
    T_link_ref = calibration.anchor.T_link_ref
    return [T_link_ref @ r.T_ref_cam if r else None for r in calibration.registrations]


def calibration_labels(
    positions_link: np.ndarray, normals_link: np.ndarray, poses: list, capture
) -> list[np.ndarray]:
    """Per frame of ``capture``, (N_i, 2) float64 pixels where the taxels at
    ``positions_link`` (N, 3) metres with ``normals_link`` (N, 3) are seen from the camera at
    ``poses[i]`` (``T_link_cam``; None: no labels)."""
    from skincal.recon.project import visible_pixels

    labels = []
    for frame, T_link_cam in zip(capture.frames, poses, strict=True):
        if T_link_cam is None:
            labels.append(np.zeros((0, 2)))
            continue
        uv, _ = visible_pixels(
            positions_link, normals_link, T_link_cam, capture.intrinsics, frame.depth, BORDER_PX
        )
        labels.append(uv)
    return labels


def labels_of(calibration, capture) -> list[np.ndarray]:
    """``calibration_labels`` of the calibration's taxels (not its thermal pads)."""
    model = calibration.model
    taxels = ~model.thermal
    return calibration_labels(
        model.positions[taxels], model.normals[taxels], view_poses(calibration), capture
    )


def missed_share(labels: list[np.ndarray], detections: list) -> float:
    """The share of ``labels`` (per frame) with no taxel detection within ``MATCH_PITCHES``
    of the labels' pitch (their median distance to the nearest other label)."""
    from scipy.spatial import cKDTree

    missed = total = 0
    for uv, found in zip(labels, detections, strict=True):
        if len(uv) < 2:
            continue
        pitch = float(np.median(cKDTree(uv).query(uv, k=2)[0][:, 1]))
        taxels = found.of_kind("taxel").uv
        total += len(uv)
        if not len(taxels):
            missed += len(uv)
            continue
        missed += int(np.sum(cKDTree(taxels).query(uv)[0] > MATCH_PITCHES * pitch))
    return missed / total if total else 0.0


def relabel_reason(calibration, labels: list[np.ndarray]) -> str | None:
    """Why a second pass is worth it (a line for the findings), or None. Modules the first
    pass saw but did not identify are no reason: the labels come from identified modules
    only, so a second pass cannot add them."""
    share = missed_share(labels, calibration.detections)
    if share >= RELABEL_MISSED_SHARE:
        return f"the detector missed {100 * share:.0f} % of the pads the views show"
    return None


def relabelled_network(capture, labels, pattern, weights=None, resample=True, progress=None):
    """The shipped (or ``weights``) dense network fine-tuned on ``labels`` (per frame) of
    ``capture``, and the ``detect.adapt.AdaptFrame`` of each frame (None: too few labels).
    ``resample``: at the network's pitch (``detect.adapt.NETWORK_PITCH_PX``), as
    ``detect_adapted`` runs it; else at the capture's own scale, as a weights file is run.
    Also the last ``detect.training.TrainResult``."""
    from skincal.detect.adapt import AdaptFrame, adapt_network
    from skincal.detect.detector import TaxelDetector

    frames = [
        AdaptFrame.from_seeds(f.color, uv, pattern.radius_pitches, resample=resample)
        for f, uv in zip(capture.frames, labels, strict=True)
    ]
    usable = [f for f in frames if f is not None]
    if not usable:
        raise SkincalError(
            "the calibration shows too few taxels in any view to relabel from", field="--adapt"
        )
    if progress is not None:
        progress("relabel and adapt", 0, 1)
    base = TaxelDetector.load(weights, use_verifier=False)
    network, result = adapt_network(base.network, usable)
    if progress is not None:
        progress("relabel and adapt", 1, 1)
    return network, frames, result


def relabelled_detections(capture, labels, fallback, pattern, weights=None, progress=None):
    """``detect.detector.FrameDetections``: the first pass's detections (``fallback``, per
    frame of ``capture``) and the pads the network fine-tuned on the calibration's own
    ``labels`` (per frame) finds where a label says a pad is seen and the first pass had none.

    Each added pad is the network's detection centred on its rings
    (``detect.pattern.centred_on_rings``), within ``MATCH_PITCHES`` of a label: the label
    says where to look, the image says where the pad is. The fine-tuned network alone finds
    fewer pads than a full detector, so it adds to the first pass rather than replace it.
    Frames without labels keep the first pass's detections."""
    from skincal.detect.adapt import adapted_detector
    from skincal.detect.detector import FrameDetections

    network, frames, _ = relabelled_network(capture, labels, pattern, weights, True, progress)
    detector = adapted_detector(network)
    return FrameDetections(
        [f.color for f in capture.frames],
        [
            old if frame is None else _added_pads(detector, frame, old)
            for frame, old in zip(frames, fallback, strict=True)
        ],
    )


def _added_pads(detector, frame, first):
    """``first`` (``Detections``) and the pads ``detector`` (fine-tuned on ``frame``'s
    labels, its ``seed_uv``) finds near a label with no first-pass taxel near it."""
    import cv2
    from scipy.spatial import cKDTree

    from skincal.detect.detector import Detections
    from skincal.detect.pattern import centred_on_rings
    from skincal.detect.scale import from_resampled, resampled

    image = np.ascontiguousarray(resampled(frame.color, frame.scale))
    found = detector.detect(image, pitch_px=frame.tuned_pitch_px, rescale=False).of_kind("taxel")
    gray = cv2.cvtColor(np.ascontiguousarray(frame.color), cv2.COLOR_RGB2GRAY)
    uv = centred_on_rings(
        gray.astype(np.float32) / 255, from_resampled(found.uv, frame.scale), frame.radius_px
    )
    if not len(uv):
        return first
    pitch = frame.pitch_px
    keep = cKDTree(frame.seed_uv).query(uv)[0] <= MATCH_PITCHES * pitch
    taxels = first.of_kind("taxel").uv
    if len(taxels):
        keep &= cKDTree(taxels).query(uv)[0] > 0.5 * pitch
    order = np.flatnonzero(keep)[np.argsort(-found.score[keep])]
    chosen: list[int] = []
    for i in order:  # one pad per place: the strongest detection
        if all(np.linalg.norm(uv[i] - uv[j]) > 0.5 * pitch for j in chosen):
            chosen.append(int(i))
    return Detections(
        np.r_[first.uv, uv[chosen]],
        np.r_[first.score, found.score[chosen]],
        np.r_[first.kind, np.full(len(chosen), "taxel", dtype=first.kind.dtype)],
    )


def measured_taxels(calibration) -> int:
    model = calibration.model
    return int(np.sum((model.sources == "measured") & ~model.thermal))


# ---- the views sidecar: where each frame's camera was, for relabelling later ----


def views_path(positions_path: Path) -> Path:
    """``RESULT.views.json`` beside ``RESULT.txt``."""
    positions_path = Path(positions_path)
    return positions_path.with_name(positions_path.stem + ".views.json")


def views_json(calibration, capture) -> str:
    """The sidecar's text: each frame's name and ``T_link_cam`` (null: left out)."""
    return (
        json.dumps(
            {
                "link": calibration.link,
                "frames": [f.name for f in capture.frames],
                "T_link_cam": [None if T is None else T.tolist() for T in view_poses(calibration)],
            },
            indent=1,
        )
        + "\n"
    )


def read_views(path: Path, capture) -> list[np.ndarray | None]:
    """``T_link_cam`` per frame of ``capture`` from a views sidecar; frames pair by name."""
    from skincal.validate import check_object, check_rigid, load_json, require

    path = Path(path)
    if not path.is_file():
        raise CaptureError(
            "no views file beside the calibration (calibrate writes it)", path=path, field="views"
        )
    data = check_object(load_json(path, error=CaptureError), path=path, field="views")
    names = require(data, "frames", path=path, error=CaptureError)
    poses = require(data, "T_link_cam", path=path, error=CaptureError)
    if (
        not isinstance(names, list)
        or not isinstance(poses, list)
        or len(names) != len(poses)
        or not all(isinstance(n, str) for n in names)
    ):
        raise CaptureError(
            "expected a list of frame names and a list of as many T_link_cam (4x4 or null)",
            path=path,
            field="frames",
        )
    by_name = dict(zip(names, poses, strict=True))
    views = []
    for frame in capture.frames:
        if frame.name not in by_name:
            raise CaptureError(
                f"frame '{frame.name}' of the capture is not in the views file",
                path=path,
                field="frames",
            )
        T = by_name[frame.name]
        field = f"T_link_cam of frame '{frame.name}'"
        views.append(
            None if T is None else check_rigid(T, path=path, field=field, error=CaptureError)
        )
    return views


def train_from_calibration(
    result_path: Path,
    capture_path: Path,
    out: Path,
    weights: Path | None = None,
    ini: Path | None = None,
    progress=None,
) -> dict:
    """Fine-tune the shipped (or ``weights``) dense network on a finished calibration's
    taxels (``result_path``, its ``*.views.json`` beside it) projected into
    ``capture_path``'s frames, and write the weights to ``out``: the base file's verifier and
    thresholds kept, no colour gate (the depth gate only), run at the capture's own scale.
    ``ini``: the part's layout, for its pad pattern. Returns a summary (labels per frame,
    frames used, seconds)."""
    import time

    from skincal.capture.source import open_capture
    from skincal.detect.filters import ANY_COLOUR
    from skincal.detect.training import save_fine_tuned
    from skincal.model.positions import read_positions
    from skincal.pipeline.detect_jobs import pad_pattern_of

    start = time.perf_counter()
    out = Path(out)
    if out.suffix != ".pt":
        raise SkincalError("the weights file must end in .pt", path=out, field="--out")
    positions = read_positions(result_path)
    used = positions.used_rows
    if not used.any():
        raise SkincalError("the calibration has no taxels", path=result_path, field="rows")
    capture = open_capture(capture_path)
    poses = read_views(views_path(result_path), capture)
    labels = calibration_labels(positions.positions[used], positions.normals[used], poses, capture)
    network, frames, _ = relabelled_network(
        capture, labels, pad_pattern_of(ini), weights, False, progress
    )
    verifier, examples = fine_tuned_verifier(capture, labels, network, weights)
    summary = {
        "labels_per_frame": [len(uv) for uv in labels],
        "frames_used": sum(f is not None for f in frames),
        "verifier_examples": examples,
        "seconds": time.perf_counter() - start,
    }
    meta = {
        # the look is learnt from this capture: no colour is assumed, the depth gate confines
        "color_gate": {
            "space": ANY_COLOUR.space,
            "low": list(ANY_COLOUR.low),
            "high": list(ANY_COLOUR.high),
        },
        # this skin's pad pitch, which the depth turns into the pitch in pixels
        "pad_pitch_m": pad_pattern_of(ini).pitch_m,
        "trained_from": {"calibration": str(result_path), "capture": str(capture_path)},
        "summary": summary,
    }
    save_fine_tuned(network, weights, out, meta, verifier)
    return summary


def fine_tuned_verifier(capture, labels, network, weights=None, epochs: int = 4):
    """The verifier of ``weights`` (default: shipped) fine-tuned on ``capture``'s frames:
    the candidates of the fine-tuned dense ``network`` and copies moved around the
    ``labels`` (per frame), labelled by them (``pipeline.detect_jobs.context_examples``).
    (network or None when the weights have no verifier, number of examples)."""
    import copy

    from scipy.spatial import cKDTree

    from skincal.detect.dataset import Cutouts
    from skincal.detect.detector import DetectorSettings, TaxelDetector
    from skincal.detect.filters import ANY_COLOUR
    from skincal.detect.networks import VERIFIER_OUTPUTS, WINDOW
    from skincal.detect.training import TrainConfig, train
    from skincal.recipe.cutouts import cutout_set
    from skincal.recipe.mining import CANDIDATE_THRESHOLD, context_examples

    base = TaxelDetector.load(weights)
    if base.verifier is None:
        return None, 0
    settings = DetectorSettings(
        pad_pitch_m=base.pad_pitch_m, gate=ANY_COLOUR, threshold=CANDIDATE_THRESHOLD
    ).scores_alone()
    candidates = TaxelDetector(network, settings=settings)
    rng = np.random.default_rng(0)
    images, targets, offsets = [], [], []
    for frame, uv in zip(capture.frames, labels, strict=True):
        if len(uv) < 3:
            continue
        found = candidates.detect(frame.color, frame.depth, capture.intrinsics.fx)
        pitch = float(np.median(cKDTree(uv).query(uv, k=2)[0][:, 1]))
        patches, target, offset = context_examples(
            frame.color, found.of_kind("taxel").uv, uv, pitch, rng
        )
        images += list(patches)
        targets += target.tolist()
        offsets += list(offset)
    if not images:
        return None, 0
    examples = cutout_set(images, targets, "context", WINDOW, offsets)
    # wrong candidates are the fewer: repeated so both classes count, as in training
    wrong = examples.subset(examples.taxel < 0.5)
    config = TrainConfig(
        network=base.name or "cnn4",
        epochs=epochs,
        batch=64,
        lr=3e-4,
        optimizer="adam",
        photometric=True,
        outputs=VERIFIER_OUTPUTS,
    )
    result = train(
        Cutouts.concatenate([examples, wrong]), None, config, copy.deepcopy(base.verifier)
    )
    return result.network, len(examples)
