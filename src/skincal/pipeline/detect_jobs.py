"""Detector jobs: detect (network or geometry, adapted or not), label photos. Training is the
recipe's (``skincal.recipe``, run by ``pipeline.train_jobs``)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from skincal.detect.pattern_detector import pattern_detections
from skincal.errors import SkincalError
from skincal.fileio import atomic_write_bytes, atomic_write_text


def _frames_of(inputs: list[Path]):
    """(name, colour, depth or None, fx or None) for capture folders, RealSense recordings
    and image files."""
    import cv2

    from skincal.capture.realsense import RECORDING_SUFFIXES
    from skincal.capture.source import open_capture

    for item in inputs:
        item = Path(item)
        if item.is_dir() or item.suffix.lower() in RECORDING_SUFFIXES:
            capture = open_capture(item)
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
    taxels = geometry.offsets_m[geometry.taxel_pads] / geometry.pitch_m
    thermal = geometry.thermal_pads
    return PadPattern(
        geometry.pitch_m,
        geometry.taxel_radius_m,
        taxels,
        geometry.offsets_m[thermal] / geometry.pitch_m if len(thermal) else None,
        float(geometry.radii_gui[thermal].max() * geometry.gui_unit_m) if len(thermal) else None,
        geometry.outline_gui * geometry.gui_unit_m / geometry.pitch_m,
    )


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
    (``pattern``: the part's ``detect.pattern.PadPattern``, for the pads' radius and its
    module layout: ``detect.adapt.detect_adapted``)."""
    from skincal.detect.adapt import AdaptFrame, adapt_network, adapted_detector, detect_adapted
    from skincal.detect.detector import Detections, TaxelDetector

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
    # the adapted network's pads must lie on the places of modules placed over the seeds,
    # with depth too: on the twin's tuning frames (seeds 3100000) that kept precision near
    # geometry's (dark 68 -> 80 %, the twin's look 57 -> 73 %) for 2-4 points of recall
    modules = pattern.module_pads
    for frame, found in zip(seeds, found_per_frame, strict=True):
        if frame is None:
            out.append(found)
            continue
        # the adapted network finds taxels; the seeds' thermal pads (geometry's, from the
        # modules placed) stay
        adapted, thermal = detect_adapted(detector, frame, modules), found.of_kind("thermal")
        out.append(
            Detections(
                np.vstack([adapted.uv, thermal.uv]),
                np.r_[adapted.score, thermal.score],
                np.r_[adapted.kind, thermal.kind],
            )
        )
    return out


def label_job(images: list[Path], out: Path, clicks: Path | None = None, size: int = 16) -> int:
    """Label photos: from a clicks CSV (headless), else in a window. Returns cutouts saved."""
    from skincal.detect.labelling import apply_clicks, label_interactively

    if clicks is not None:
        return apply_clicks(images, clicks, out, size)
    return label_interactively(images, out, size)
