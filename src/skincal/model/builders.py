"""Building ``SkinModel``s: flat from a layout, in 3D from module frames (URDF) plus the layout,
from a positions file, and mirrored to the other body side."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from skincal.errors import ModelError
from skincal.geometry.fit import fit_plane
from skincal.model.findings import Finding, Severity
from skincal.model.layout import SkinLayout
from skincal.model.module_geometry import (
    GUI_UNIT_M,
    PADS_PER_MODULE,
    TRIANGLE_10PAD,
    ModuleGeometry,
    PadKind,
)
from skincal.model.placement import layout_handedness, resolve_in_plane_angles
from skincal.model.positions import PositionsFile
from skincal.model.skin_model import ModulePlacement, SkinModel

# Above this neighbour misfit (GUI units ~ mm) a module's placement is reported as doubtful.
NEIGHBOUR_MISFIT_GUI = 3.0


def module_pad_rows(module_id: int, geometry: ModuleGeometry):
    """Taxel ids (12,), pad indices (12,) and thermal flags (12,) of one module's rows."""
    pads = np.arange(geometry.n_pads)
    thermal = np.array([k is PadKind.THERMAL for k in geometry.kinds])
    return module_id * PADS_PER_MODULE + pads, pads, thermal


def _assemble(frame, part, per_module, placements, findings) -> SkinModel:
    """Concatenate per-module arrays (ids, pads, thermal, positions, normals, source)."""
    if not per_module:
        raise ModelError(f"no module of '{part}' could be placed")
    columns = list(zip(*per_module, strict=False))
    return SkinModel(
        frame=frame,
        taxel_ids=np.concatenate(columns[0]).astype(int),
        module_ids=np.concatenate(columns[1]).astype(int),
        pads=np.concatenate(columns[2]).astype(int),
        positions=np.vstack(columns[3]),
        normals=np.vstack(columns[4]),
        thermal=np.concatenate(columns[5]).astype(bool),
        sources=np.concatenate(columns[6]).astype(object),
        placements=placements,
        findings=tuple(findings),
        part=part,
    )


def flat_model_from_layout(layout: SkinLayout) -> SkinModel:
    """The layout as a flat sheet: z = 0, normals +z, metres (GUI unit = 1.016 mm)."""
    per_module, placements = [], {}
    for sensor in layout.modules:
        ids, pads, thermal = module_pad_rows(sensor.module_id, sensor.geometry)
        xy = sensor.pads_gui() * GUI_UNIT_M
        positions = np.c_[xy, np.zeros(len(xy))]
        normals = np.tile([0.0, 0.0, 1.0], (len(xy), 1))
        per_module.append(
            (
                ids,
                np.full(len(ids), sensor.module_id),
                pads,
                positions,
                normals,
                thermal,
                np.full(len(ids), "layout"),
            )
        )
        T = np.eye(4)
        a = np.radians(sensor.orientation_deg)
        T[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
        T[:2, 3] = sensor.xy * GUI_UNIT_M
        placements[sensor.module_id] = ModulePlacement(sensor.module_id, T, "layout")
    return _assemble("layout", layout.name, per_module, placements, layout.findings)


def model_from_module_frames(
    layout: SkinLayout,
    frames: dict[int, np.ndarray],
    frame: str,
    source: str = "frames",
) -> SkinModel:
    """3D model from one frame per module (``T_frame_module`` (4, 4), z = outward normal,
    x arbitrary) and the layout, which fixes each module's in-plane angle (see placement).

    Modules of the layout without a frame are reported, not placed; frames without a layout
    row likewise.
    """
    by_id = layout.by_id()
    ids = np.array([m for m in frames if m in by_id], dtype=int)
    findings: list[Finding] = [*layout.findings, *_frame_set_findings(layout, frames, source)]
    if not len(ids):
        raise ModelError(
            f"no module of layout '{layout.name}' has a frame in {source}",
            path=layout.path,
            field="--link",
        )
    T_all = np.stack([np.asarray(frames[m], dtype=float) for m in ids])
    centres = np.array([by_id[m].xy for m in ids])
    handedness = layout_handedness(centres, T_all)
    if handedness < 0:
        findings.append(
            Finding(
                Severity.WARNING,
                "layout-mirror-view",
                "the layout shows this part as a mirror image of its 3D "
                "arrangement; pads are placed accordingly",
                (),
                str(layout.path),
            )
        )
    estimates = resolve_in_plane_angles(centres, T_all, ids, handedness)
    flip = np.diag([float(handedness), 1.0])
    per_module, placements = [], {}
    for k, module in enumerate(ids):
        sensor = by_id[module]
        estimate = estimates[k]
        c, s = np.cos(estimate.angle_rad), np.sin(estimate.angle_rad)
        R_tangent_layout = np.array([[c, -s], [s, c]]) @ flip
        offsets_gui = sensor.pads_gui() - sensor.xy
        tangent = offsets_gui @ R_tangent_layout.T * GUI_UNIT_M
        T_frame_module = T_all[k]
        local = np.c_[tangent, np.zeros(len(tangent))]
        positions = local @ T_frame_module[:3, :3].T + T_frame_module[:3, 3]
        normal = T_frame_module[:3, 2] / np.linalg.norm(T_frame_module[:3, 2])
        pad_ids, pads, thermal = module_pad_rows(module, sensor.geometry)
        per_module.append(
            (
                pad_ids,
                np.full(len(pads), module),
                pads,
                positions,
                np.tile(normal, (len(pads), 1)),
                thermal,
                np.full(len(pads), f"{source}+layout"),
            )
        )
        T_module, mirrored = _placed_module_frame(sensor, R_tangent_layout, T_frame_module)
        misfit = estimate.residual_gui * GUI_UNIT_M * 1e3
        confidence = (
            0.5
            if not estimate.neighbours
            else float(np.clip(1.0 - misfit / (2 * NEIGHBOUR_MISFIT_GUI), 0.0, 1.0))
        )
        placements[int(module)] = ModulePlacement(
            int(module),
            T_module,
            estimate.method,
            confidence,
            misfit,
            len(estimate.neighbours),
            mirrored,
        )
        findings.extend(_angle_findings(layout, int(module), estimate, source))
    return _assemble(frame, layout.name, per_module, placements, findings)


def _frame_set_findings(layout: SkinLayout, frames: dict, source: str) -> list[Finding]:
    """Findings for the layout's modules without a frame in ``source`` and the frames
    without a layout row."""
    by_id = layout.by_id()
    missing = sorted(set(by_id) - set(frames))
    extra = sorted(set(frames) - set(by_id))
    findings = []
    if missing:
        findings.append(
            Finding(
                Severity.WARNING,
                "module-sets-differ",
                f"{len(missing)} module(s) of the layout have no 3D frame in {source}: not placed",
                tuple(missing),
                str(layout.path),
            )
        )
    if extra:
        findings.append(
            Finding(
                Severity.WARNING,
                "module-sets-differ",
                f"{len(extra)} frame(s) in {source} have no row in the layout",
                tuple(extra),
                str(layout.path),
            )
        )
    return findings


def _placed_module_frame(
    sensor, R_tangent_layout: np.ndarray, T_frame_module: np.ndarray
) -> tuple[np.ndarray, bool]:
    """``T_frame_module`` (4, 4) with x along the pads' own x axis as placed (the layout row
    ``sensor``'s orientation and mirror, then ``R_tangent_layout`` (2, 2) into the frame's
    tangent plane), z its normal; and whether the pads are placed mirrored."""
    a = np.radians(sensor.orientation_deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    mirror = np.diag([-1.0 if sensor.mirror else 1.0, 1.0])
    axes_tangent = R_tangent_layout @ rot @ mirror  # columns: pad x and y axes
    normal = T_frame_module[:3, 2] / np.linalg.norm(T_frame_module[:3, 2])
    x_axis = T_frame_module[:3, :2] @ axes_tangent[:, 0]
    T_module = np.eye(4)
    T_module[:3, 0] = x_axis / np.linalg.norm(x_axis)
    T_module[:3, 2] = normal
    T_module[:3, 1] = np.cross(normal, T_module[:3, 0])
    T_module[:3, 3] = T_frame_module[:3, 3]
    return T_module, bool(np.linalg.det(axes_tangent) < 0)


def _angle_findings(layout: SkinLayout, module: int, estimate, source: str) -> list[Finding]:
    """A finding where module ``module``'s in-plane angle ``estimate`` disagrees with some
    neighbours, or rests on none."""
    if estimate.outliers:
        return [
            Finding(
                Severity.WARNING,
                "layout-3d-neighbours",
                f"module {module}: neighbour(s) {list(estimate.outliers)} lie in another "
                f"direction in {source} than in the layout",
                (module, *estimate.outliers),
                str(layout.path),
            )
        ]
    if not estimate.neighbours:
        return [
            Finding(
                Severity.INFO,
                "isolated-module",
                f"module {module} has no neighbour with a frame; its angle is {estimate.method}",
                (module,),
                str(layout.path),
            )
        ]
    return []


def urdf_module_frames(robot, link: str, pattern: str | None = None) -> dict[int, np.ndarray]:
    """The URDF's skin module frames on ``link``: module id -> ``T_link_module`` (4, 4)."""
    kwargs = {} if pattern is None else {"pattern": pattern}
    named = robot.skin_frames(link, **kwargs)
    if not named:
        with_frames = ", ".join(f"{k} ({v})" for k, v in robot.links_with_skin_frames().items())
        raise ModelError(
            f"robot '{robot.name}' has no skin module frames on link '{link}'"
            + (f"; links with skin frames: {with_frames}" if with_frames else ""),
            path=robot.urdf_path,
            field="--link",
        )
    return {m: T for m, (_, T) in named.items()}


def model_from_urdf(layout: SkinLayout, robot, link: str, pattern: str | None = None) -> SkinModel:
    """3D model from the URDF's module frames on ``link`` plus the layout, the frames as they
    are (``model.frame_repair`` checks them against the layout)."""
    frames = urdf_module_frames(robot, link, pattern)
    return model_from_module_frames(layout, frames, link, source=f"urdf:{robot.name}")


def is_placeholder_normals(normals: np.ndarray) -> bool:
    """True when normals carry no information: all zero, not unit, or all the same vector."""
    if not len(normals):
        return True
    norms = np.linalg.norm(normals, axis=1)
    if np.any(np.abs(norms - 1.0) > 0.05):
        return True
    return bool(np.all(np.abs(normals - normals[0]) < 1e-9))


def orient_outward(points: np.ndarray, normals: np.ndarray, mesh=None) -> np.ndarray:
    """Flip ``normals`` (N, 3) at ``points`` (N, 3) to point outward.

    With ``mesh`` (a trimesh of the link, same frame) each normal agrees with the nearest face's
    normal; without, it points away from the centroid of all points (right for the convex
    shells skin covers). Where that evidence is weak (a side face of the mesh is nearest, or the
    part is flat), a normal takes the side of its nearest confidently oriented neighbour.
    """
    points = np.asarray(points, dtype=float)
    normals = np.array(normals, dtype=float)
    if not len(points):
        return normals
    if mesh is not None:
        _, _, faces = mesh.nearest.on_surface(points)
        reference = mesh.face_normals[faces]
        min_cos = 0.5
    else:
        reference = points - points.mean(axis=0)
        reference /= np.maximum(np.linalg.norm(reference, axis=1, keepdims=True), 1e-12)
        min_cos = 0.2
    cosines = np.einsum("ij,ij->i", normals, reference)
    confident = np.abs(cosines) >= min_cos
    normals[confident & (cosines < 0)] *= -1.0
    if not confident.any():
        confident[0] = True  # flat and no mesh: at least make all normals agree
    anchors = np.flatnonzero(confident)
    for i in np.flatnonzero(~confident):
        nearest = anchors[np.argmin(np.linalg.norm(points[anchors] - points[i], axis=1))]
        if np.dot(normals[i], normals[nearest]) < 0:
            normals[i] *= -1.0
    return normals


def model_from_positions(
    positions_file: PositionsFile,
    layout: SkinLayout | None = None,
    mesh=None,
    geometry: ModuleGeometry = TRIANGLE_10PAD,
) -> SkinModel:
    """Model from a positions file's used rows.

    Pad kinds come from the layout's sensor types when given, else ``geometry``. Normals: the
    file's when real; when placeholders, each module's plane normal, oriented outward (by
    ``mesh``, the link's trimesh in the file's frame, when given). Placements: the module
    pattern fitted onto its rows (``module_fit``).
    """
    pf = positions_file
    used = pf.used_rows
    by_id = layout.by_id() if layout is not None else {}
    source = str(pf.path) if pf.path else "positions"
    per_module = []
    for module in pf.module_ids:
        rows = np.arange(module * PADS_PER_MODULE, min((module + 1) * PADS_PER_MODULE, pf.n_rows))
        rows = rows[used[rows]]
        module_geometry = by_id[module].geometry if module in by_id else geometry
        thermal_pads = set(module_geometry.thermal_pads.tolist()) if module_geometry else set()
        pads = rows - module * PADS_PER_MODULE
        per_module.append(
            (
                rows,
                np.full(len(rows), module),
                pads,
                pf.positions[rows],
                pf.normals[rows],
                np.array([p in thermal_pads for p in pads]),
                np.full(len(rows), source),
            )
        )
    if not per_module:
        raise ModelError("the positions file has no used rows", path=pf.path, field="[calibration]")
    model = _assemble(pf.name, layout.name if layout else Path(source).stem, per_module, {}, [])
    fits = fit_modules(model, by_id, geometry, mesh)
    placeholder = is_placeholder_normals(pf.normals[used])
    normals = model.normals.copy()
    sources = model.sources.copy()
    if placeholder:
        for i, module in enumerate(model.module_ids):
            fit = fits.get(int(module))
            usable = fit is not None and not fit.collapsed
            normals[i] = fit.T_frame_module[:3, 2] if usable else 0.0
            sources[i] = f"{source} (normal: module plane)" if usable else source
    else:
        normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    placements = {
        module: ModulePlacement(
            module,
            fit.T_frame_module,
            "positions file",
            1.0 if fit.rms_mm < 0.5 else 0.5,
            fit.rms_mm,
            0,
        )
        for module, fit in fits.items()
    }
    return replace(model, normals=normals, sources=sources, placements=placements)


def with_thermal_pads(model: SkinModel, layout: SkinLayout) -> SkinModel:
    """``model`` plus the thermal pads its placed modules lack, flagged ``thermal``, where the
    module's pattern puts them (``T_frame_module`` of its placement). A positions file gives
    thermal pads zero rows, so a model read from one has none, and a file written from it
    would mark them -1 (unused) in ``taxel2Repr`` where the robot's files say -2."""
    by_id = layout.by_id()
    extra = []
    for module, placement in sorted(model.placements.items()):
        sensor = by_id.get(int(module))
        if sensor is None or sensor.geometry is None:
            continue
        have = set(model.pads[model.module_ids == module].tolist())
        pads = np.array([p for p in sensor.geometry.thermal_pads if p not in have], dtype=int)
        if not len(pads):
            continue
        T = placement.T_frame_module
        offsets = np.c_[sensor.geometry.offsets_m[pads], np.zeros(len(pads))]
        extra.append(
            (
                module * PADS_PER_MODULE + pads,
                np.full(len(pads), module),
                pads,
                offsets @ T[:3, :3].T + T[:3, 3],
                np.tile(T[:3, 2], (len(pads), 1)),
                np.ones(len(pads), bool),
                np.full(len(pads), "thermal pad: module pattern"),
            )
        )
    if not extra:
        return model
    columns = list(zip(*extra, strict=True))
    return replace(
        model,
        taxel_ids=np.r_[model.taxel_ids, np.concatenate(columns[0])],
        module_ids=np.r_[model.module_ids, np.concatenate(columns[1])],
        pads=np.r_[model.pads, np.concatenate(columns[2])],
        positions=np.vstack([model.positions, *columns[3]]),
        normals=np.vstack([model.normals, *columns[4]]),
        thermal=np.r_[model.thermal, np.concatenate(columns[5])],
        sources=np.r_[model.sources, np.concatenate(columns[6]).astype(object)],
    )


def fit_modules(model: SkinModel, by_id, geometry: ModuleGeometry, mesh=None) -> dict:
    """Module id -> ``ModuleFit`` of the pattern onto the model's rows (>= 3 pads)."""
    from skincal.model.module_fit import fit_module

    planes = {}
    for module in model.modules:
        rows = model.module_rows(module)
        rows = rows[~model.thermal[rows]]
        points = model.positions[rows]
        if len(rows) >= 3:  # collapsed modules too: fit_module flags them
            planes[int(module)] = (rows, fit_plane(points))
    if not planes:
        return {}
    mods = list(planes)
    centres = np.array([planes[m][1].centroid for m in mods])
    outward = orient_outward(centres, np.array([planes[m][1].normal for m in mods]), mesh)
    fits = {}
    for k, module in enumerate(mods):
        rows = planes[module][0]
        module_geometry = by_id[module].geometry if module in by_id else geometry
        if module_geometry is None:
            continue
        fit = fit_module(model.positions[rows], model.pads[rows], module_geometry, outward[k])
        if fit is not None:
            fits[module] = fit
    return fits


def model_from_module_poses(
    layout: SkinLayout | None,
    poses: dict[int, np.ndarray],
    frame: str,
    source: str,
    geometry: ModuleGeometry = TRIANGLE_10PAD,
    methods: dict[int, str] | None = None,
) -> SkinModel:
    """Rigid modules at known poses ``T_frame_module`` (4, 4; x along the pads' x axis,
    z outward): every pad at ``T @ offset``; pad kinds from the layout's types when given."""
    by_id = layout.by_id() if layout is not None else {}
    per_module, placements = [], {}
    for module, T in sorted(poses.items()):
        module_geometry = by_id[module].geometry if module in by_id else geometry
        pad_ids, pads, thermal = module_pad_rows(module, module_geometry)
        local = np.c_[module_geometry.offsets_m, np.zeros(len(pads))]
        positions = local @ T[:3, :3].T + T[:3, 3]
        per_module.append(
            (
                pad_ids,
                np.full(len(pads), module),
                pads,
                positions,
                np.tile(T[:3, 2], (len(pads), 1)),
                thermal,
                np.full(len(pads), source),
            )
        )
        method = (methods or {}).get(module, source)
        placements[int(module)] = ModulePlacement(int(module), np.asarray(T, dtype=float), method)
    name = layout.name if layout is not None else source
    return _assemble(frame, name, per_module, placements, [])


def rigid_model_from_positions(
    positions_file: PositionsFile, layout: SkinLayout, mesh=None, max_rms_mm: float = 1.0
) -> SkinModel:
    """Physical rigid modules from a positions file and its layout.

    Modules whose rows fit the pad pattern keep the fitted pose (mirrored rows are taken as
    the unmirrored module they must be); collapsed or misshapen modules keep their centre
    row, take the normal of the surface through their neighbours' centres, and the in-plane
    angle the layout gives (``model_from_module_frames``). Used where a clean model of a real
    part is needed, e.g. as the digital twin's ground truth.
    """
    model = model_from_positions(positions_file, layout, mesh)
    fits = fit_modules(model, layout.by_id(), TRIANGLE_10PAD, mesh)
    good = {m: f for m, f in fits.items() if not f.collapsed and f.rms_mm <= max_rms_mm}
    poses = {m: f.T_frame_module for m, f in good.items()}
    methods = {m: "fitted to the file's rows" for m in good}
    others = [int(m) for m in model.modules if int(m) not in good and int(m) in layout.by_id()]
    if others:
        centres = {
            int(m): model.positions[model.module_rows(m)].mean(axis=0) for m in model.modules
        }
        for m in others:
            rows = model.module_rows(m)
            centre_rows = rows[model.pads[rows] == layout.module(m).geometry.centre_pad]
            if len(centre_rows):
                centres[m] = model.positions[centre_rows[0]]
        ids = np.array(sorted(centres))
        points = np.array([centres[m] for m in ids])
        frames = {}
        for m in others:
            nearest = np.argsort(np.linalg.norm(points - centres[m], axis=1))[:7]
            normal = (
                fit_plane(points[nearest]).normal if len(nearest) >= 3 else np.array([0, 0, 1.0])
            )
            T = np.eye(4)
            T[:3, 2] = normal
            helper = np.array([1.0, 0, 0]) if abs(normal[0]) < 0.9 else np.array([0, 1.0, 0])
            T[:3, 0] = np.cross(helper, normal) / np.linalg.norm(np.cross(helper, normal))
            T[:3, 1] = np.cross(T[:3, 2], T[:3, 0])
            T[:3, 3] = centres[m]
            frames[m] = T
        outward = orient_outward(
            np.array([frames[m][:3, 3] for m in others]),
            np.array([frames[m][:3, 2] for m in others]),
            mesh,
        )
        for k, m in enumerate(others):
            if np.dot(outward[k], frames[m][:3, 2]) < 0:
                frames[m][:3, 2] *= -1
                frames[m][:3, 1] *= -1
        all_frames = {**{m: T for m, T in poses.items()}, **frames}
        resolved = model_from_module_frames(layout, all_frames, model.frame, source="layout")
        for m in others:
            poses[m] = resolved.placements[m].T_frame_module
            methods[m] = "centre row + layout angle"
    return model_from_module_poses(layout, poses, model.frame, "rigid fit", methods=methods)
