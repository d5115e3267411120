"""The calibrate job: capture -> detect -> lift -> fuse -> identify -> anchor -> positions file.

``calibrate`` does the work on loaded inputs and returns everything a report needs;
``calibrate_job`` loads the user's files, runs it, and writes the outputs atomically.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from skincal.anchor.plan import AnchorEvidence, AnchorInputs, plan_anchor, run_anchor
from skincal.capture.types import Capture, Frame
from skincal.errors import CaptureError, RegistrationError, SkincalError
from skincal.geometry.transforms import scaled_frame
from skincal.identify.identify import Identification, layout_geometry
from skincal.model.layout import SkinLayout
from skincal.model.metric_scale import (
    DEPTH_SCALE_CHOICES,
    PITCH_ACCURACY,
    depth_correction,
    estimate_metric_scale,
)
from skincal.model.skin_model import SkinModel
from skincal.pipeline.progress import report
from skincal.recon.fuse import FusedTaxels
from skincal.recon.register import ViewRegistration, skin_surface_in_reference
from skincal.result import Calibration

# of the modules seen; fewer: the layout is not this part's. Over the calibration benchmark's
# 30 calibrations with the right layout the share is 0.94-1.0; torso.ini on the demo part's
# capture explains 8 of 12 modules (0.67) with the detector shipped now, 6 with the one before
MIN_IDENTIFIED_SHARE = 0.8


def _detect_and_lift(capture: Capture, detector, progress=None):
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
    report(progress, "detect taxels", len(capture.frames), len(capture.frames))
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


@dataclass
class PartInputs:
    """The loaded inputs of one calibration besides its capture: the skinGui ``layout``; the
    ``link`` the taxels are given in; a ``prior`` ``SkinModel`` (link frame) or None; the
    link's CAD ``mesh`` (trimesh, link frame) or None; the ``anchor`` asked for
    (``anchor.plan.ANCHOR_CHOICES``); ``fill`` the unseen pads from the layout;
    ``skin_thickness_m`` above the mesh (None: the anchor's default); ``markers`` marker id ->
    (3,) centre in the link frame; ``choose_origin(capture, reference, registrations,
    identification) -> module id`` for the origin anchor; ``depth_scale`` when to correct the
    fused skin by the depth scale its pads' pitch measures (``model.metric_scale``:
    ``DEPTH_SCALE_CHOICES``; views placed by their known poses are corrected by the poses)."""

    layout: SkinLayout
    link: str
    prior: SkinModel | None = None
    mesh: object = None
    anchor: str = "auto"
    fill: bool = True
    skin_thickness_m: float | None = None
    markers: dict | None = None
    choose_origin: Callable | None = None
    depth_scale: str = "auto"

    def anchor_inputs(self, capture: Capture) -> AnchorInputs:
        return AnchorInputs(
            prior=self.prior is not None,
            markers=bool(self.markers),
            origin=self.choose_origin is not None,
            poses=all(f.T_link_cam is not None for f in capture.frames),
        )


@dataclass
class FusedViews:
    """The views registered and fused: ``fused`` pads and ``surface_ref``,
    ``surface_normals_ref`` (M, 3) the observed skin in the fused frame; ``registrations``
    per view; ``findings`` (views left out); ``depth_factor`` how many times the fused frame
    was scaled about its origin after fusion (``scaled``: a depth scale corrected)."""

    fused: FusedTaxels
    registrations: list[ViewRegistration]
    surface_ref: np.ndarray
    surface_normals_ref: np.ndarray
    findings: list[str]
    depth_factor: float = 1.0

    def scaled(self, factor: float) -> FusedViews:
        """Everything in the fused frame ``factor`` times further from its origin, the
        reference camera: what a depth ``1 / factor`` times too long made too large."""
        return FusedViews(
            self.fused.scaled(factor),
            [r.scaled(factor) for r in self.registrations],
            self.surface_ref * factor,
            self.surface_normals_ref,
            self.findings,
            self.depth_factor * factor,
        )


def calibrate(capture: Capture, part: PartInputs, detector=None, progress=None) -> Calibration:
    """Calibrate one skin part from ``capture`` (``detector``: the shipped network by default);
    raises a ``SkincalError`` naming what is missing when the capture or the anchor cannot
    give a result."""
    from skincal.detect.detector import TaxelDetector
    from skincal.identify.assemble import MeasuredPads, calibrated_model

    if not capture.frames:
        raise CaptureError("the capture has no frames", path=capture.source or None)
    plan = plan_anchor(part.anchor, part.anchor_inputs(capture))
    timings: dict[str, float] = {}
    start = time.perf_counter()
    capture, depth_offset, findings = _depth_realigned(capture)
    detections, lifted = _detect_and_lift(capture, detector or TaxelDetector.load(), progress)
    timings["detect+lift"] = time.perf_counter() - start
    reference = _reference_view(capture, lifted)
    if plan.places_views_by_poses:
        capture, lifted, pose_findings = _depth_agreeing_with_poses(
            capture, detections, lifted, layout_geometry(part.layout).pitch_m
        )
        findings += pose_findings
    start = time.perf_counter()
    views = _fused_views(capture, lifted, reference, plan, layout_geometry(part.layout), progress)
    timings["register+fuse"] = time.perf_counter() - start
    start = time.perf_counter()
    identification = _identified(views.fused, part, capture)
    metric_scale = None
    if not plan.places_views_by_poses:
        metric_scale = _pitch_scale(views.fused, identification, part.layout)
        factor = depth_correction(metric_scale, part.depth_scale)
        if factor != 1.0:
            views = views.scaled(factor)
            identification = identification.scaled(factor)
    timings["identify"] = time.perf_counter() - start
    report(progress, "identify and anchor", 1, 2)
    start = time.perf_counter()
    result = _anchored(plan, part, capture, views, identification, reference)
    timings["anchor"] = time.perf_counter() - start
    report(progress, "identify and anchor", 2, 2)
    findings += views.findings + list(identification.findings)
    if result.note:
        findings.append(f"anchor: {result.note}")
    if not result:
        raise RegistrationError(
            f"anchoring in link '{part.link}' failed: {result.reason}", field="--link"
        )
    fused = views.fused
    model = calibrated_model(
        identification,
        MeasuredPads(fused.points, fused.n_views, fused.std_m),
        part.layout,
        result.T_link_ref,
        part.link,
        part.fill,
        views.surface_ref,
    )
    return Calibration(
        model,
        fused,
        identification,
        result,
        views.registrations,
        reference,
        detections,
        part.link,
        timings,
        findings,
        metric_scale,
        views.depth_factor,
        depth_offset,
    )


def _depth_realigned(capture: Capture):
    """(capture, its ``recon.alignment.DepthOffset`` or None, findings): the depth moved back
    onto the colour when the silhouettes put it a pixel or more beside it."""
    from skincal.recon.alignment import depth_offset, realigned_depth

    offset = depth_offset(capture.frames)
    if offset is None:
        return capture, None, []
    if not offset.realigns:
        return capture, offset, []
    frames = [replace(f, depth=realigned_depth(f.depth, offset)) for f in capture.frames]
    moved = replace(capture, frames=frames)
    return moved, offset, [f"{offset.describe()}: the depth moved onto the colour"]


def _pitch_scale(fused: FusedTaxels, identification, layout: SkinLayout):
    """The depth scale the identified modules' pads measure (``model.metric_scale``), in the
    fused frame; None with too few modules measured."""
    from skincal.identify.assemble import MeasuredPads, calibrated_model

    pads = MeasuredPads(fused.points, fused.n_views, fused.std_m)
    in_ref = calibrated_model(identification, pads, layout, np.eye(4), "ref", fill=False)
    return estimate_metric_scale(in_ref, layout)


def _reference_view(capture: Capture, lifted) -> int:
    """The view with the most taxels lifted; a ``CaptureError`` when none shows skin."""
    counts = [int(np.sum(t.kind == "taxel")) for t in lifted]
    if max(counts) < 5:
        raise CaptureError(
            f"no skin found: {max(counts)} taxels with depth in the best frame "
            "(is the skin in view, uncovered, and is there depth?)",
            path=capture.source or None,
        )
    return int(np.argmax(counts))


def _fused_views(capture, lifted, reference, plan, geometry, progress=None) -> FusedViews:
    """The views registered (placed by their poses when ``plan`` says so) and their taxels
    fused in the reference view's frame."""
    from skincal.recon.fuse import fuse_taxels
    from skincal.recon.lift import LiftedTaxels, camera_frame

    report(progress, "register views", 0, 1)
    clouds, registrations = _register(
        capture, lifted, reference, plan.places_views_by_poses, geometry
    )
    observations = LiftedTaxels.concatenate(
        [
            t.transformed(r.T_ref_cam, camera_frame(r.view), "ref")
            for t, r in zip(lifted, registrations, strict=True)
            if r
        ],
        "ref",
    )
    # the observed skin surface in the fused frame: for the mesh anchors and the fills
    surface, surface_normals = skin_surface_in_reference(clouds, registrations)
    report(progress, "register views", 1, 1)
    report(progress, "identify and anchor", 0, 2)
    left_out = [f"view {r.view} left out: {r.reason}" for r in registrations if not r]
    return FusedViews(fuse_taxels(observations), registrations, surface, surface_normals, left_out)


def _identified(fused: FusedTaxels, part: PartInputs, capture: Capture) -> Identification:
    """The fused pads' modules and ids; a ``RegistrationError`` when the layout explains too
    few of the modules seen (not this part's layout, or not skin)."""
    from skincal.identify.identify import identify

    identification = identify(fused.points, fused.normals, fused.kind, part.layout, part.prior)
    seen = len(identification.modules)
    if seen == 0:
        raise RegistrationError(
            f"no module found: the {int(np.sum(fused.kind == 'taxel'))} taxels detected form "
            "no module of the layout's pattern (too few, or not the skin)",
            path=capture.source or None,
        )
    if identification.n_consistent < max(1, MIN_IDENTIFIED_SHARE * seen):
        raise RegistrationError(
            f"the layout '{part.layout.name}' explains only {identification.n_consistent} of "
            f"the {seen} modules seen: is it the .ini of this part?",
            path=part.layout.path,
        )
    return identification


def _anchored(plan, part, capture, views: FusedViews, identification, reference):
    """The ``anchor.plan.AnchorEvidence`` the chosen anchor needs, and its result."""
    from skincal.anchor.markers import markers_seen
    from skincal.identify.identify import module_frames_in

    T_ref_cams = [r.T_ref_cam if r else None for r in views.registrations]
    evidence = AnchorEvidence(
        views.fused.points,
        views.fused.kind,
        identification.pad_ids,
        views.surface_ref,
        views.surface_normals_ref,
        mesh=part.mesh,
        skin_thickness_m=part.skin_thickness_m,
        prior=part.prior,
        markers_link=part.markers,
        T_link_cams=[f.T_link_cam for f in capture.frames],
        T_ref_cams=T_ref_cams,
        reference=reference,
    )
    if plan.method == "markers":
        # the markers are lifted on the frames' own depth: scaled as the fused pads were
        factor = views.depth_factor
        unscaled = [None if T is None else scaled_frame(T, 1.0 / factor) for T in T_ref_cams]
        seen = markers_seen(capture.frames, unscaled, capture.intrinsics)
        seen = {marker: [factor * p for p in points] for marker, points in seen.items()}
        evidence = replace(evidence, markers_seen_ref=seen)
    elif plan.method == "origin":
        module = part.choose_origin(capture, reference, views.registrations, identification)
        frames = module_frames_in(identification, np.eye(4))
        evidence = replace(evidence, module_frames_ref=frames, origin_module=int(module))
    return run_anchor(plan.method, evidence)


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


# a depth this far off is corrected all the same, and the user warned: a camera so far off
# needs its own calibration (or intrinsic.json's depth_scale is wrong)
SCALE_WARN = 0.02


def _depth_scale_reported(calibration, layout) -> None:
    """The capture's depth scale as the pads' pitch measured it (``model.metric_scale``) into
    the findings, with what was done about it and a warning when it is far from 1. Measured on
    the calibrated model here when the calibration did not (views placed by known poses)."""
    estimate = calibration.metric_scale
    if estimate is None:
        estimate = estimate_metric_scale(calibration.model, layout)
        calibration.metric_scale = estimate
    if estimate is None:
        calibration.findings.append("depth scale: too few modules measured to check it")
        return
    off = abs(estimate.scale - 1.0)
    line = estimate.describe() + (
        f": corrected (the skin scaled by {calibration.depth_factor:.4f})"
        if calibration.depth_factor != 1.0
        else f": not corrected (--depth-scale given, or within the pitch's own error, "
        f"{100 * PITCH_ACCURACY:g} %, of 1: --depth-scale pitch corrects all the same)"
    )
    if off > SCALE_WARN + 3.0 * estimate.std_error:
        line += f"; {100 * off:.1f} % off: check depth_scale in intrinsic.json"
    calibration.findings.append(line)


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


@dataclass(frozen=True)
class CalibrateRequest:
    """What ``skincal calibrate`` was asked for, the files as the user named them.

    ``method``: the detector (``network``, or ``geometry`` for a look the network never saw).
    ``adapt``: True: the network fine-tuned on that detector's pads first (``detect.adapt``),
    and, after the calibration, on the calibration's own taxels projected into the views
    (``pipeline.relabel``), then the part calibrated again from its detections; None: that
    second pass only when the first one needs it (``relabel.relabel_reason``); False: never.
    ``detections``: a folder of the user's own detections (``NNNNNN.csv`` per frame,
    ``detect.detections_file``) in place of a detector; with them there is no second pass
    unless ``adapt`` is True. ``depth_scale``: when to correct the capture's depth scale by the
    pads' pitch (``model.metric_scale.DEPTH_SCALE_CHOICES``: when clearly off, always, never)."""

    capture: Path
    ini: Path
    link: str
    out: Path
    robot: str | None = None
    urdf: Path | None = None
    prior: str | None = None
    anchor: str = "auto"
    report: Path | None = None
    fill: bool = True
    skin_thickness_m: float | None = None
    weights: Path | None = None
    markers: Path | None = None
    origin_module: int | None = None
    pick_origin: bool = False
    rerun: Path | None = None
    method: str = "network"
    adapt: bool | None = None
    detections: Path | None = None
    depth_scale: str = "auto"

    def check(self) -> None:
        """The options checked before any work: a failed one must leave nothing behind."""
        from skincal.pipeline.detect_jobs import check_method

        check_method(self.method)
        if self.depth_scale not in DEPTH_SCALE_CHOICES:
            raise SkincalError(
                f"unknown depth scale '{self.depth_scale}' (use {', '.join(DEPTH_SCALE_CHOICES)})",
                field="--depth-scale",
            )
        if self.detections is not None and self.method != "network":
            raise SkincalError(
                "give --detections or --method geometry, not both", field="--detections"
            )
        if Path(self.out).suffix.lower() != ".txt":
            raise SkincalError("the positions file must end in .txt", path=self.out, field="--out")
        if self.rerun is not None and Path(self.rerun).suffix != ".rrd":
            raise SkincalError(
                "the rerun recording must end in .rrd", path=self.rerun, field="--rerun"
            )

    @property
    def second_pass(self) -> bool | None:
        """``adapt``, where the user's own detections are measured as given unless asked."""
        return False if self.detections is not None and self.adapt is None else self.adapt

    def anchor_inputs(self, capture: Capture) -> AnchorInputs:
        return AnchorInputs(
            prior=bool(self.prior),
            markers=self.markers is not None,
            origin=self.origin_module is not None or self.pick_origin,
            poses=all(f.T_link_cam is not None for f in capture.frames),
        )

    @property
    def inputs(self) -> tuple[Path, ...]:
        """The user's files that no output may overwrite."""
        prior = Path(self.prior) if self.prior and self.prior != "urdf" else None
        return tuple(p for p in (self.ini, prior, self.urdf) if p)


def calibrate_job(request: CalibrateRequest, progress=None) -> Calibration:
    """Calibrate ``request.capture`` and write ``request.out`` (positions file), its sidecars
    (``*.taxels.csv``, ``*.views.json``) and, with ``request.report``, the report folder.
    Inputs are never overwritten; outputs are atomic. The second calibration of
    ``request.adapt`` is kept when it measured more taxels and identified no fewer modules."""
    from skincal.capture.source import open_capture
    from skincal.model.layout import read_layout
    from skincal.pipeline.detect_jobs import pad_pattern_of

    request.check()
    capture = open_capture(request.capture)
    layout = read_layout(request.ini)
    plan = plan_anchor(request.anchor, request.anchor_inputs(capture))
    part = _loaded_part(request, layout, plan)
    pattern = pad_pattern_of(request.ini)
    detector = _detector_of(request, capture, pattern, progress)

    def calibrate_with(detector, capture):
        return calibrate(capture, part, detector, progress)

    calibration = calibrate_with(detector, capture)
    adapt = request.second_pass
    if adapt is not False:
        calibration = _relabelled(
            calibration, capture, pattern, request.weights, adapt, calibrate_with
        )
    _depth_scale_reported(calibration, layout)
    _published(request, calibration, capture, layout, part.prior)
    return calibration


def _loaded_part(request: CalibrateRequest, layout: SkinLayout, plan) -> PartInputs:
    """The request's robot, link mesh, prior, markers and origin loaded, with the anchor
    ``plan`` chose. A robot description is loaded for URDF priors and the mesh anchor, and
    checks the link; known poses or a prior file anchor a link no URDF describes (e.g. the
    demo part)."""
    from skincal.model.urdf import RobotDescription

    needs_robot = (
        request.robot is not None
        or request.urdf is not None
        or request.prior == "urdf"
        or plan.needs_mesh
    )
    robot = RobotDescription.load(robot=request.robot, urdf=request.urdf) if needs_robot else None
    mesh = None
    if robot is not None:
        robot.check_link(request.link)
        try:
            mesh = robot.link_mesh(request.link)
        except SkincalError:
            mesh = None  # a link without a mesh: anchor by prior or poses only
    prior = load_prior(request.prior, layout, robot, request.link) if request.prior else None
    choose_origin = None
    if request.origin_module is not None:

        def choose_origin(*_):
            return request.origin_module

    elif request.pick_origin:
        from skincal.pipeline.pick import pick_origin_module

        choose_origin = pick_origin_module
    markers = None
    if request.markers is not None:
        from skincal.anchor.markers import read_markers

        markers = read_markers(request.markers)
    return PartInputs(
        layout,
        request.link,
        prior,
        mesh,
        plan.method,
        request.fill,
        request.skin_thickness_m,
        markers,
        choose_origin,
        request.depth_scale,
    )


def _detector_of(request: CalibrateRequest, capture: Capture, pattern, progress=None):
    """The request's detector: the user's detections, geometry, or the network (its weights
    fine-tuned on the capture first with ``adapt``)."""
    from skincal.detect.detector import TaxelDetector
    from skincal.detect.pattern_detector import PatternDetector
    from skincal.pipeline.detect_jobs import adapted_frame_detections

    if request.detections is not None:
        from skincal.detect.detections_file import detections_folder

        detector = detections_folder(request.detections, capture)
    elif request.method == "geometry":
        detector = PatternDetector(pattern)
    else:
        # the depth's pitch in pixels is this skin's, whatever the networks learnt from
        detector = TaxelDetector.load(request.weights, pad_pitch_m=pattern.pitch_m)
    if request.adapt:
        detector = adapted_frame_detections(detector, capture, pattern, request.weights, progress)
    return detector


def _published(request: CalibrateRequest, calibration, capture, layout, prior) -> None:
    """The positions file, its sidecars and the report, published at once or none of them;
    then the rerun recording."""
    from skincal.fileio import atomic_write_text, published_together
    from skincal.pipeline.model_jobs import export_model
    from skincal.pipeline.relabel import views_json, views_path

    out = Path(request.out)
    with published_together(out.parent):
        export_model(calibration.model, layout, out, protect=request.inputs)
        atomic_write_text(views_path(out), views_json(calibration, capture))
        if request.report is not None:
            from skincal.report.calibration_report import write_calibration_report

            write_calibration_report(calibration, capture, layout, prior, Path(request.report))
    if request.rerun is not None:
        from skincal.report.rerun_log import write_rerun

        write_rerun(calibration, capture, request.rerun)
