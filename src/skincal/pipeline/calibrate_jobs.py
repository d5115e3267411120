"""The calibrate job: capture -> detect -> lift -> fuse -> identify -> anchor -> positions file.

``calibrate`` does the work on loaded inputs and returns everything a report needs;
``calibrate_job`` loads the user's files, runs it, and writes the outputs atomically.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skincal.anchor.result import AnchorResult
from skincal.capture.types import Capture, Frame
from skincal.errors import CaptureError, RegistrationError, SkincalError
from skincal.identify.identify import Identification, layout_geometry
from skincal.model.layout import SkinLayout
from skincal.model.metric_scale import MetricScale, estimate_metric_scale
from skincal.model.skin_model import SkinModel
from skincal.recon.fuse import FusedTaxels
from skincal.recon.register import ViewRegistration

ANCHORS = ("auto", "prior", "mesh", "poses", "markers", "origin")
# of the modules seen; fewer: the layout is not this part's. Over the calibration benchmark's
# 30 calibrations with the right layout the share is 0.94-1.0; torso.ini on the demo part's
# capture explains 8 of 12 modules (0.67) with the detector shipped now, 6 with the one before
MIN_IDENTIFIED_SHARE = 0.8


@dataclass
class Calibration:
    """Everything one calibration produced. ``model``: the calibrated taxels in the link frame;
    ``fused`` pads in the reference view's camera frame; ``detections`` per frame;
    ``timings`` seconds per stage; ``findings`` one line each."""

    model: SkinModel
    fused: FusedTaxels
    identification: Identification
    anchor: AnchorResult
    registrations: list[ViewRegistration]
    reference_view: int
    detections: list
    link: str
    timings: dict[str, float] = field(default_factory=dict)
    findings: list[str] = field(default_factory=list)
    metric_scale: MetricScale | None = None  # the capture's depth scale, from the pads' pitch

    @property
    def n_taxels(self) -> int:
        return self.model.n_taxels

    def summary(self) -> str:
        measured = int(np.sum((self.model.sources == "measured") & ~self.model.thermal))
        return (
            f"{self.n_taxels} taxels ({measured} measured) in {self.identification.n_identified} "
            f"modules; anchor: {self.anchor.describe()}; "
            f"{sum(self.timings.values()):.1f} s"
        )


def _detect_and_lift(capture: Capture, detector, progress=None):
    from skincal.pipeline.progress import report
    from skincal.recon.lift import lift_detections

    detections, lifted = [], []
    for index, frame in enumerate(capture.frames):
        report(progress, "detect taxels", index, len(capture.frames))
        found = detector.detect(frame.color, frame.depth, capture.intrinsics.fx)
        detections.append(found)
        lifted.append(
            lift_detections(
                found.uv, frame.depth, capture.intrinsics, found.kind, found.score, index
            )
        )
    return detections, lifted


def _module_proposals(lifted, geometry):
    """``propose(i, j)`` for register_views: poses from modules matched between two views."""
    from skincal.identify.correspond import pose_proposals
    from skincal.identify.modules import find_modules

    modules = {}

    def of(i):
        if i not in modules:
            modules[i] = find_modules(lifted[i].points, lifted[i].normals, lifted[i].kind, geometry)
        return modules[i]

    def propose(i, j):
        a, b = lifted[i], lifted[j]
        return pose_proposals(of(i), a.points, a.kind, of(j), b.points, b.kind)

    return propose


# known poses: a depth scale off by more than this is corrected before the views are placed
# (the views' agreement measures it to about 0.15 %; below, exact captures stay untouched)
POSE_SCALE_CORRECTED_ABOVE = 0.003


def _depth_agreeing_with_poses(capture: Capture, detections, lifted, pitch_m: float):
    """``(capture, lifted, findings)``: with known poses, the depth rescaled (and the
    detections lifted again) when the views' taxels meet best at another depth scale
    (``recon.depth_scale``); as given otherwise."""
    from skincal.recon.depth_scale import depth_scale_from_poses
    from skincal.recon.lift import lift_detections

    taxels = [t.points[t.kind == "taxel"] for t in lifted]
    scale = depth_scale_from_poses(taxels, [f.T_link_cam for f in capture.frames], pitch_m)
    if scale is None or abs(scale - 1.0) <= POSE_SCALE_CORRECTED_ABOVE:
        return capture, lifted, []
    frames = [Frame(f.color, f.depth * scale, f.name, f.T_link_cam) for f in capture.frames]
    capture = Capture(capture.intrinsics, frames, capture.source)
    lifted = [
        lift_detections(found.uv, frame.depth, capture.intrinsics, found.kind, found.score, i)
        for i, (found, frame) in enumerate(zip(detections, frames, strict=True))
    ]
    line = (
        f"depth scale from the known poses: the views meet with the depth times {scale:.4f}; "
        "corrected"
    )
    return capture, lifted, [line]


def _register(capture: Capture, lifted, reference: int, use_poses: bool, geometry):
    from skincal.recon.register import register_views, view_clouds

    clouds = [
        view_clouds(frame.depth, capture.intrinsics, taxels, frame.color)
        for frame, taxels in zip(capture.frames, lifted, strict=True)
    ]
    poses = [frame.T_link_cam for frame in capture.frames]
    if use_poses and all(T is not None for T in poses):
        T_ref_link = np.linalg.inv(poses[reference])
        registrations = [
            ViewRegistration(i, T_ref_link @ T, True, "poses" if i != reference else "reference")
            for i, T in enumerate(poses)
        ]
    else:
        from_modules = _module_proposals(lifted, geometry)
        if all(T is not None for T in poses):
            # known poses, when the anchor is another: the first proposal, refined on the images
            def propose(i, j):
                return [np.linalg.inv(poses[j]) @ poses[i], *from_modules(i, j)]

        else:
            propose = from_modules
        registrations = register_views(clouds, reference, propose=propose)
    return clouds, registrations


def _surface(clouds, registrations):
    points, normals = [], []
    for cloud, registration in zip(clouds, registrations, strict=True):
        if not registration:
            continue
        T = registration.T_ref_cam
        points.append(np.asarray(cloud.skin.points) @ T[:3, :3].T + T[:3, 3])
        normals.append(np.asarray(cloud.skin.normals) @ T[:3, :3].T)
    return np.concatenate(points), np.concatenate(normals)


def calibrate(
    capture: Capture,
    layout: SkinLayout,
    link: str,
    prior: SkinModel | None = None,
    mesh=None,
    anchor: str = "auto",
    detector=None,
    fill: bool = True,
    skin_thickness_m: float | None = None,
    markers: dict | None = None,
    choose_origin=None,
    progress=None,
) -> Calibration:
    """Calibrate one skin part from ``capture``; raises a ``SkincalError`` naming what is
    missing when the capture or the anchor cannot give a result. ``markers``: marker id ->
    (3,) centre in the link frame (the markers anchor). ``choose_origin(capture, reference,
    registrations, identification) -> module id`` picks the origin module (the origin anchor).
    """
    from skincal.anchor.mesh import SKIN_THICKNESS_M, anchor_by_mesh
    from skincal.anchor.poses import anchor_by_poses
    from skincal.anchor.prior import anchor_by_prior
    from skincal.detect.detector import TaxelDetector
    from skincal.identify.assemble import calibrated_model
    from skincal.identify.identify import identify
    from skincal.pipeline.progress import report
    from skincal.recon.fuse import fuse_taxels
    from skincal.recon.lift import LiftedTaxels

    if anchor not in ANCHORS:
        raise SkincalError(f"unknown anchor '{anchor}'; use {', '.join(ANCHORS)}", field="--anchor")
    if not capture.frames:
        raise CaptureError("the capture has no frames", path=capture.source or None)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    detector = detector or TaxelDetector.load()
    detections, lifted = _detect_and_lift(capture, detector, progress)
    report(progress, "detect taxels", len(capture.frames), len(capture.frames))
    timings["detect+lift"] = time.perf_counter() - start
    counts = [int(np.sum(t.kind == "taxel")) for t in lifted]
    if max(counts) < 5:
        raise CaptureError(
            f"no skin found: {max(counts)} taxels with depth in the best frame "
            "(is the skin in view, uncovered, and is there depth?)",
            path=capture.source or None,
        )
    reference = int(np.argmax(counts))
    poses_known = all(f.T_link_cam is not None for f in capture.frames)
    if anchor == "poses" and not poses_known:
        raise CaptureError("--anchor poses needs poses.json in the capture", field="poses.json")
    if anchor == "origin" and choose_origin is None:
        raise SkincalError(
            "--anchor origin needs --pick-origin or --origin-module", field="--anchor"
        )
    if anchor == "markers" and not markers:
        raise SkincalError("--anchor markers needs --markers FILE.csv", field="--markers")
    if anchor == "auto":
        anchor = (
            "markers"
            if markers
            else "prior"
            if prior is not None
            else "poses"
            if poses_known
            else "mesh"
        )
    pose_findings = []
    if anchor == "poses":
        capture, lifted, pose_findings = _depth_agreeing_with_poses(
            capture, detections, lifted, layout_geometry(layout).pitch_m
        )
    start = time.perf_counter()
    report(progress, "register views", 0, 1)
    clouds, registrations = _register(
        capture, lifted, reference, anchor == "poses", layout_geometry(layout)
    )
    findings = pose_findings + [
        f"view {r.view} left out: {r.reason}" for r in registrations if not r
    ]
    observations = LiftedTaxels.concatenate(
        [t.transformed(r.T_ref_cam) for t, r in zip(lifted, registrations, strict=True) if r]
    )
    fused = fuse_taxels(observations, "ref")
    # the observed skin surface in the fused frame: for the mesh anchors and the fills
    surface, surface_normals = _surface(clouds, registrations)
    report(progress, "register views", 1, 1)
    report(progress, "identify and anchor", 0, 2)
    timings["register+fuse"] = time.perf_counter() - start
    start = time.perf_counter()
    identification = identify(fused.points, fused.normals, fused.kind, layout, prior)
    findings += list(identification.findings)
    timings["identify"] = time.perf_counter() - start
    report(progress, "identify and anchor", 1, 2)
    seen = len(identification.modules)
    if seen == 0:
        raise RegistrationError(
            f"no module found: the {int(np.sum(fused.kind == 'taxel'))} taxels detected form "
            "no module of the layout's pattern (too few, or not the skin)",
            path=capture.source or None,
        )
    if identification.n_consistent < max(1, MIN_IDENTIFIED_SHARE * seen):
        raise RegistrationError(
            f"the layout '{layout.name}' explains only {identification.n_consistent} of the "
            f"{seen} modules seen: is it the .ini of this part?",
            path=layout.path,
        )
    start = time.perf_counter()
    if anchor == "prior":
        if prior is None:
            raise SkincalError("--anchor prior needs --prior", field="--anchor")
        result = anchor_by_prior(fused.points, identification.pad_ids, prior)
        if result and mesh is not None:
            from skincal.anchor.refine import refine_on_mesh

            row_of = {int(t): i for i, t in enumerate(prior.taxel_ids)}
            pads = [i for i, t in enumerate(identification.pad_ids) if int(t) in row_of]
            result = refine_on_mesh(
                result,
                surface,
                surface_normals,
                fused.points[pads],
                prior.positions[[row_of[int(identification.pad_ids[i])] for i in pads]],
                mesh,
                SKIN_THICKNESS_M if skin_thickness_m is None else skin_thickness_m,
            )
    elif anchor == "markers":
        result = _markers_anchor(capture, registrations, markers)
    elif anchor == "origin":
        from skincal.anchor.origin import anchor_by_module
        from skincal.identify.identify import module_frames_in

        module = choose_origin(capture, reference, registrations, identification)
        result = anchor_by_module(int(module), module_frames_in(identification, np.eye(4)))
    elif anchor == "poses":
        result = anchor_by_poses(
            [f.T_link_cam for f in capture.frames],
            [r.T_ref_cam if r else None for r in registrations],
            reference,
        )
    else:
        if mesh is None:
            raise SkincalError(
                "anchoring on the link mesh needs the robot's URDF (--robot or --urdf)",
                field="--link",
            )
        result = anchor_by_mesh(
            surface,
            surface_normals,
            fused.points[fused.kind == "taxel"],
            mesh,
            SKIN_THICKNESS_M if skin_thickness_m is None else skin_thickness_m,
        )
    timings["anchor"] = time.perf_counter() - start
    report(progress, "identify and anchor", 2, 2)
    if result.note:
        findings.append(f"anchor: {result.note}")
    if not result:
        raise RegistrationError(
            f"anchoring in link '{link}' failed: {result.reason}", field="--link"
        )
    model = calibrated_model(
        identification,
        fused.points,
        layout,
        result.T_link_ref,
        link,
        fused.n_views,
        fused.std_m,
        fill,
        surface,
    )
    return Calibration(
        model,
        fused,
        identification,
        result,
        registrations,
        reference,
        detections,
        link,
        timings,
        findings,
    )


def _markers_anchor(capture: Capture, registrations, markers: dict):
    """Markers seen in every registered view, lifted on their own squares, in the fused frame."""
    from skincal.anchor.markers import anchor_by_markers, detect_markers
    from skincal.recon.lift import lift_detections

    seen: dict[int, list] = {}
    for frame, registration in zip(capture.frames, registrations, strict=True):
        if not registration:
            continue
        ids, centres, _ = detect_markers(frame.color)
        T = registration.T_ref_cam
        for marker, centre in zip(ids, centres, strict=True):
            # one at a time: a centre without depth under it is dropped, and its id with it
            lifted = lift_detections(centre[None], frame.depth, capture.intrinsics, radius_m=6e-3)
            if len(lifted):
                seen.setdefault(int(marker), []).append(T[:3, :3] @ lifted.points[0] + T[:3, 3])
    return anchor_by_markers(seen, markers)


def load_prior(prior: str, layout: SkinLayout, robot, link: str) -> SkinModel:
    """``--prior urdf`` (module frames of ``link`` + layout) or a positions file in ``link``."""
    from skincal.model.builders import model_from_positions, model_from_urdf
    from skincal.model.positions import read_positions

    if prior == "urdf":
        return model_from_urdf(layout, robot, link)
    path = Path(prior)
    if not path.is_file():
        raise SkincalError("no such prior file (give 'urdf' or a positions file)", path=path)
    positions = read_positions(path, link)
    mesh = robot.link_mesh(link) if robot is not None else None
    return model_from_positions(positions, layout, mesh)


# the pads' pitch tells the scale to +-0.5-1 % on curved or noisy skin (a module bent on a
# shell is shorter chord-wise than its pattern): reported, and warned about beyond this
SCALE_WARN = 0.02


def _depth_scale_reported(calibration, layout) -> None:
    """The capture's depth scale as the pads' pitch measures it (``model.metric_scale``) into
    the calibration and its findings, with a warning when it is far from 1."""
    estimate = estimate_metric_scale(calibration.model, layout)
    calibration.metric_scale = estimate
    if estimate is None:
        calibration.findings.append("depth scale: too few modules measured to check it")
        return
    off = abs(estimate.scale - 1.0)
    warn = off > SCALE_WARN + 3.0 * estimate.std_error
    calibration.findings.append(
        estimate.describe()
        + (
            f": {100 * off:.1f} % off; check depth_scale in intrinsic.json"
            if warn
            else " (curved modules read up to about 1 % small)"
        )
    )


def _relabelled(calibration, capture, pattern, weights, forced, calibrate_with) -> Calibration:
    """The better of ``calibration`` and a second one from the network fine-tuned on its own
    labels (``pipeline.relabel``); run when ``forced`` or when the first pass needs it. What
    was done goes into the findings."""
    from skincal.pipeline.relabel import (
        labels_of,
        measured_taxels,
        relabel_reason,
        relabelled_detections,
    )

    labels = labels_of(calibration, capture)
    reason = relabel_reason(calibration, labels)
    if not forced and reason is None:
        return calibration
    why = reason or "--adapt"
    start = time.perf_counter()
    try:
        detector = relabelled_detections(capture, labels, calibration.detections, pattern, weights)
        adapting = time.perf_counter() - start
        second = calibrate_with(detector, capture)
    except SkincalError as exc:
        calibration.findings.append(f"relabelled pass ({why}) gave nothing: {exc}")
        return calibration
    before, after = measured_taxels(calibration), measured_taxels(second)
    kept = (
        after > before
        and second.identification.n_consistent >= calibration.identification.n_consistent
    )
    line = (
        f"relabelled pass ({why}): {before} -> {after} measured taxels, "
        f"{calibration.identification.n_consistent} -> {second.identification.n_consistent} "
        f"modules identified; {'kept' if kept else 'the first pass kept'}"
    )
    chosen = second if kept else calibration
    chosen.findings.append(line)
    if kept:
        chosen.timings["first pass"] = sum(calibration.timings.values())
        chosen.timings["relabel+adapt"] = adapting
    else:
        chosen.timings["second pass"] = time.perf_counter() - start
    return chosen


def calibrate_job(
    capture_path: Path,
    ini: Path,
    link: str,
    out: Path,
    robot_name: str | None = None,
    urdf: Path | None = None,
    prior: str | None = None,
    anchor: str = "auto",
    report: Path | None = None,
    fill: bool = True,
    skin_thickness_m: float | None = None,
    weights: Path | None = None,
    markers: Path | None = None,
    origin_module: int | None = None,
    pick_origin: bool = False,
    progress=None,
    rerun: Path | None = None,
    method: str = "network",
    adapt: bool | None = None,
    detections: Path | None = None,
) -> Calibration:
    """Calibrate ``capture_path`` and write ``out`` (positions file), its sidecars
    (``*.taxels.csv``, ``*.views.json``) and, with ``report``, the report folder. Inputs are
    never overwritten; outputs are atomic.

    ``method``: the detector (``network``, or ``geometry`` for a look the network never saw).
    ``adapt``: True: the network fine-tuned on that detector's pads first (``detect.adapt``),
    and, after the calibration, on the calibration's own taxels projected into the views
    (``pipeline.relabel``), then the part calibrated again from its detections; None: that
    second pass only when the first one needs it (``relabel.relabel_reason``); False: never.
    The second calibration is kept when it measured more taxels and identified no fewer
    modules. ``detections``: a folder of the user's own detections (``NNNNNN.csv`` per frame,
    ``detect.detections_file``) in place of a detector; with them there is no second pass
    unless ``adapt`` is True."""
    from skincal.capture.realsense import read_any
    from skincal.detect.detector import TaxelDetector
    from skincal.model.layout import read_layout
    from skincal.model.urdf import RobotDescription
    from skincal.pipeline.detect_jobs import (
        PatternDetector,
        adapted_frame_detections,
        check_method,
    )
    from skincal.pipeline.model_jobs import export_model

    out = Path(out)
    check_method(method)
    if detections is not None and method != "network":
        raise SkincalError("give --detections or --method geometry, not both", field="--detections")
    if detections is not None and adapt is None:
        adapt = False  # the user's own detections are measured as given, unless asked
    if out.suffix.lower() != ".txt":
        raise SkincalError("the positions file must end in .txt", path=out, field="--out")
    if rerun is not None and Path(rerun).suffix != ".rrd":
        # checked before the work: a failed option must not leave the other outputs behind
        raise SkincalError("the rerun recording must end in .rrd", path=rerun, field="--rerun")
    capture = read_any(capture_path)
    layout = read_layout(ini)
    poses_known = all(f.T_link_cam is not None for f in capture.frames)
    # a robot description is needed for URDF priors and the mesh anchor, and checks --link;
    # known poses or a prior file anchor a link no URDF describes (e.g. the demo part)
    needs_robot = (
        robot_name is not None
        or urdf is not None
        or prior == "urdf"
        or anchor == "mesh"
        or (
            anchor == "auto"
            and not prior
            and not poses_known
            and markers is None
            and origin_module is None
            and not pick_origin
        )
    )
    robot = RobotDescription.load(robot=robot_name, urdf=urdf) if needs_robot else None
    mesh = None
    if robot is not None:
        robot.check_link(link)
        try:
            mesh = robot.link_mesh(link)
        except SkincalError:
            mesh = None  # a link without a mesh: anchor by prior or poses only
    prior_model = load_prior(prior, layout, robot, link) if prior else None
    choose_origin = None
    if origin_module is not None:

        def choose_origin(*_):
            return origin_module

        anchor = "origin" if anchor == "auto" else anchor
    elif pick_origin:
        from skincal.pipeline.pick import pick_origin_module

        choose_origin = pick_origin_module
        anchor = "origin" if anchor == "auto" else anchor
    known_markers = None
    if markers is not None:
        from skincal.anchor.markers import read_markers

        known_markers = read_markers(markers)
    from skincal.pipeline.detect_jobs import pad_pattern_of

    pattern = pad_pattern_of(ini)
    if detections is not None:
        from skincal.detect.detections_file import detections_folder

        detector = detections_folder(detections, capture)
    elif method == "geometry":
        detector = PatternDetector(pattern)
    else:
        # the depth's pitch in pixels is this skin's, whatever the networks learnt from
        detector = TaxelDetector.load(weights, pad_pitch_m=pattern.pitch_m)
    if adapt:
        detector = adapted_frame_detections(detector, capture, pattern, weights, progress)

    def calibrate_with(detector, capture):
        return calibrate(
            capture,
            layout,
            link,
            prior_model,
            mesh,
            anchor,
            detector,
            fill,
            skin_thickness_m,
            known_markers,
            choose_origin,
            progress,
        )

    calibration = calibrate_with(detector, capture)
    if adapt is not False:
        calibration = _relabelled(calibration, capture, pattern, weights, adapt, calibrate_with)
    _depth_scale_reported(calibration, layout)
    protect = tuple(p for p in (ini, Path(prior) if prior and prior != "urdf" else None, urdf) if p)
    from skincal.fileio import atomic_write_text, published_together
    from skincal.pipeline.relabel import views_json, views_path

    # the positions file, its sidecars and the report are published at once, or none of them
    with published_together(out.parent):
        export_model(calibration.model, layout, out, protect=protect)
        atomic_write_text(views_path(out), views_json(calibration, capture))
        if report is not None:
            from skincal.report.calibration_report import write_calibration_report

            write_calibration_report(calibration, capture, layout, prior_model, Path(report))
    if rerun is not None:
        from skincal.report.rerun_log import write_rerun

        write_rerun(calibration, capture, rerun)
    return calibration
