"""``skincal lint``: cross-check skin layouts, positions files and URDF module frames.

Every check runs and every problem is reported (nothing stops at the first). Each file is
checked on its own, then every pair that is given: ``.ini`` vs positions, ``.ini`` vs URDF
frames, positions vs URDF frames. Findings name the check, the modules (triangles) and why.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import permutations

import numpy as np

from skincal.geometry.fit import fit_plane
from skincal.model.builders import fit_modules, is_placeholder_normals, model_from_module_frames
from skincal.model.findings import Finding, Severity
from skincal.model.layout import SkinLayout
from skincal.model.module_geometry import PADS_PER_MODULE, TRIANGLE_10PAD
from skincal.model.placement import misplaced_modules
from skincal.model.positions import THERMAL, UNUSED, PositionsFile
from skincal.model.skin_model import SkinModel

NON_FLAT_MM = 0.3  # rms off-plane of a module's taxels (CAD-based files are exactly flat)
SHAPE_MM = 0.6  # rms misfit of the pad pattern (rigid module)
POSITION_MM = 4.0  # centre disagreement between two 3D sources
NORMAL_DEG = 15.0  # normal disagreement between two 3D sources
ANGLE_DEG = 15.0  # in-plane pad angle disagreement with the layout


@dataclass
class LintReport:
    findings: list[Finding] = field(default_factory=list)

    def add(self, severity, check, message, triangles=(), source=""):
        self.findings.append(
            Finding(Severity(severity), check, message, tuple(int(t) for t in triangles), source)
        )

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.severity is Severity.ERROR]

    def flagged_modules(self, min_severity: Severity = Severity.WARNING) -> set[int]:
        """Module ids named by findings at or above ``min_severity``."""
        order = [Severity.INFO, Severity.WARNING, Severity.ERROR]
        return {
            t
            for f in self.findings
            if order.index(f.severity) >= order.index(min_severity)
            for t in f.triangles
        }

    def to_json(self) -> dict:
        return {"findings": [f.to_json() for f in self.findings]}


def _name(obj) -> str:
    path = getattr(obj, "path", None) or getattr(obj, "urdf_path", None)
    return str(path) if path is not None else str(obj)


# --- each file on its own -------------------------------------------------------------------


def lint_layout(layout: SkinLayout, report: LintReport) -> None:
    report.findings.extend(layout.findings)
    centres = layout.centres_gui()
    if len(centres) >= 2:
        d = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        ids = layout.module_ids
        for i, j in zip(*np.nonzero(np.triu(d < 5.0)), strict=False):
            report.add(
                "error",
                "overlapping-modules",
                f"modules {ids[i]} and {ids[j]} are {d[i, j]:.1f} GUI units apart in the "
                "layout (they overlap)",
                (ids[i], ids[j]),
                _name(layout),
            )


def expected_taxel2repr(model: SkinModel, n_rows: int, layout: SkinLayout | None) -> np.ndarray:
    """What ``taxel2Repr`` must hold for this file's used modules."""
    expected = np.full(n_rows, UNUSED, dtype=int)
    by_id = layout.by_id() if layout is not None else {}
    for module in model.modules:
        geometry = by_id[module].geometry if module in by_id else TRIANGLE_10PAD
        base = int(module) * PADS_PER_MODULE
        for pad in range(geometry.n_pads):
            if base + pad < n_rows:
                thermal = pad in geometry.thermal_pads
                expected[base + pad] = THERMAL if thermal else base + geometry.centre_pad
    return expected


def _check_taxel2repr_length(pf: PositionsFile, report: LintReport, source: str) -> None:
    """``taxel2Repr`` must be there and have one entry per row of the file."""
    n_repr = len(pf.taxel2repr)
    if n_repr == 0:
        report.add("error", "taxel2repr-missing", "no taxel2Repr list in the header", (), source)
    elif n_repr != pf.n_rows:
        uncovered = np.unique(
            np.flatnonzero(pf.used_rows)[np.flatnonzero(pf.used_rows) >= n_repr] // 12
        )
        severity = "error" if len(uncovered) else "warning"
        report.add(
            severity,
            "taxel2repr-length",
            f"taxel2Repr has {n_repr} entries for {pf.n_rows} rows"
            + (f"; {len(uncovered)} calibrated module(s) have no entry" if len(uncovered) else ""),
            uncovered,
            source,
        )


def _check_taxel2repr_content(
    pf: PositionsFile,
    model: SkinModel,
    report: LintReport,
    layout: SkinLayout | None,
    source: str,
) -> None:
    """Each ``taxel2Repr`` entry vs what the calibrated modules (and the layout) require."""
    n_repr = len(pf.taxel2repr)
    expected = expected_taxel2repr(model, pf.n_rows, layout)
    k = min(n_repr, pf.n_rows)
    wrong = np.flatnonzero(pf.taxel2repr[:k] != expected[:k])
    used = pf.used_rows[:k]
    thermal_as_unused = wrong[(expected[wrong] == THERMAL) & (pf.taxel2repr[wrong] == UNUSED)]
    other = np.setdiff1d(wrong, thermal_as_unused)
    real = other[used[other] | (pf.taxel2repr[other] != UNUSED)]
    if len(thermal_as_unused):
        report.add(
            "warning",
            "taxel2repr-content",
            f"{len(thermal_as_unused)} thermal pad entries are -1 (unused) instead of -2",
            np.unique(thermal_as_unused // 12),
            source,
        )
    if len(real):
        examples = ", ".join(
            f"row {r}: {pf.taxel2repr[r]} (expected {expected[r]})" for r in real[:3]
        )
        report.add(
            "error",
            "taxel2repr-content",
            f"{len(real)} taxel2Repr entries disagree with the calibrated rows: {examples}",
            np.unique(real // 12),
            source,
        )


def _check_placeholder_normals(pf: PositionsFile, report: LintReport, source: str) -> None:
    """Normals that are the same placeholder on every used row carry no information."""
    used = pf.used_rows
    if used.any() and is_placeholder_normals(pf.normals[used]):
        report.add(
            "warning",
            "placeholder-normals",
            f"normals carry no information (e.g. {np.round(pf.normals[used][0], 3).tolist()} "
            "on every row); skincal uses each module's plane normal instead",
            (),
            source,
        )


def _check_collapsed_modules(fits: dict, report: LintReport, source: str) -> None:
    """Modules whose rows are mostly one copied point are not a calibration of their taxels."""
    collapsed = [m for m, f in fits.items() if f.collapsed]
    if collapsed:
        report.add(
            "error",
            "collapsed-module",
            f"{len(collapsed)} module(s) have most rows copied from one point (e.g. the "
            "centre): not a calibration of their taxels",
            collapsed,
            source,
        )


def _module_shape_problems(
    model: SkinModel, fits: dict
) -> tuple[list[tuple[int, float]], list[tuple[int, float]], list[int]]:
    """Non-collapsed modules that are not flat, misfit the pad pattern, or are mirrored.

    Returns (non_flat [(module, rms mm)], misshapen [(module, rms mm)], mirrored [module]).
    """
    non_flat, misshapen, mirrored = [], [], []
    for module, fit in fits.items():
        if fit.collapsed:
            continue
        rows = model.module_rows(module)
        rows = rows[~model.thermal[rows]]
        plane = fit_plane(model.positions[rows])
        if plane.rms * 1e3 > NON_FLAT_MM:
            non_flat.append((module, plane.rms * 1e3))
        if fit.rms_mm > SHAPE_MM:
            misshapen.append((module, fit.rms_mm))
        if fit.mirrored:
            mirrored.append(module)
    return non_flat, misshapen, mirrored


def _check_module_shapes(model: SkinModel, fits: dict, report: LintReport, source: str) -> None:
    """Report modules that are not flat, do not match the pad pattern, or are mirrored."""
    non_flat, misshapen, mirrored = _module_shape_problems(model, fits)
    if non_flat:
        report.add(
            "warning",
            "non-flat-module",
            f"{len(non_flat)} module(s) are not flat (rms off-plane up to "
            f"{max(v for _, v in non_flat):.2f} mm)",
            [m for m, _ in non_flat],
            source,
        )
    if misshapen:
        report.add(
            "warning",
            "module-shape",
            f"{len(misshapen)} module(s) do not match the pad pattern (rms up to "
            f"{max(v for _, v in misshapen):.2f} mm)",
            [m for m, _ in misshapen],
            source,
        )
    if mirrored and len(mirrored) == len(fits):
        report.add(
            "info",
            "outward-ambiguous",
            "every module's pads appear mirrored: the outward side of this part is "
            "probably the other one (give the link mesh to decide)",
            (),
            source,
        )
    elif mirrored:
        report.add(
            "error",
            "mirror",
            f"{len(mirrored)} module(s) have their pads mirrored seen from outside, which "
            "no real module is: rows in the wrong order",
            mirrored,
            source,
        )


def lint_positions(
    pf: PositionsFile,
    model: SkinModel,
    report: LintReport,
    layout: SkinLayout | None = None,
    mesh=None,
) -> dict:
    """Checks of a positions file alone; returns the module fits for the cross checks."""
    source = _name(pf)
    _check_taxel2repr_length(pf, report, source)
    if len(pf.taxel2repr):
        _check_taxel2repr_content(pf, model, report, layout, source)
    _check_placeholder_normals(pf, report, source)
    by_id = layout.by_id() if layout is not None else {}
    fits = fit_modules(model, by_id, TRIANGLE_10PAD, mesh)
    _check_collapsed_modules(fits, report, source)
    _check_module_shapes(model, fits, report, source)
    return fits


# --- pairs of sources -----------------------------------------------------------------------


def _sets_differ(a_ids, b_ids, a_name, b_name, report):
    only_a = sorted(set(map(int, a_ids)) - set(map(int, b_ids)))
    only_b = sorted(set(map(int, b_ids)) - set(map(int, a_ids)))
    if only_a:
        report.add(
            "warning",
            "module-sets-differ",
            f"{len(only_a)} module(s) in {a_name} are missing from {b_name}",
            only_a,
            a_name,
        )
    if only_b:
        report.add(
            "warning",
            "module-sets-differ",
            f"{len(only_b)} module(s) in {b_name} are missing from {a_name}",
            only_b,
            b_name,
        )


def diagnose_permutation(
    centres_a: dict[int, np.ndarray],
    centres_b: dict[int, np.ndarray],
    suspects: list[int],
    tolerance_m: float,
) -> list[tuple[str, tuple[int, ...]]]:
    """Explain disagreeing modules as swaps or longer permutations: module ``a`` of source A
    sits where source B has module ``p(a)``. Returns [(kind, cycle ids)] and leaves the rest
    as ('misplaced', (id,))."""
    suspects = [m for m in suspects if m in centres_a and m in centres_b]
    target_of = {}
    for a in suspects:
        hits = [
            b
            for b in suspects
            if b != a and np.linalg.norm(centres_a[a] - centres_b[b]) <= tolerance_m
        ]
        if len(hits) == 1:
            target_of[a] = hits[0]
    out, seen = [], set()
    for start in suspects:
        if start in seen:
            continue
        cycle, current = [start], target_of.get(start)
        while current is not None and current not in cycle:
            cycle.append(current)
            current = target_of.get(current)
        if current == start and len(cycle) >= 2:
            out.append(("swap" if len(cycle) == 2 else "permutation", tuple(cycle)))
            seen.update(cycle)
    for m in suspects:
        if m not in seen:
            out.append(("misplaced", (m,)))
    return out


def _report_positions_disagreement(centres_a, centres_b, name_a, name_b, report):
    common = sorted(set(centres_a) & set(centres_b))
    far = [m for m in common if np.linalg.norm(centres_a[m] - centres_b[m]) > POSITION_MM * 1e-3]
    for kind, ids in diagnose_permutation(centres_a, centres_b, far, POSITION_MM * 1e-3):
        if kind == "misplaced":
            m = ids[0]
            d = np.linalg.norm(centres_a[m] - centres_b[m]) * 1e3
            report.add(
                "error",
                "position-mismatch",
                f"module {m} is {d:.1f} mm from where {name_b} has it",
                ids,
                name_a,
            )
        else:
            chain = " -> ".join(map(str, ids + (ids[0],)))
            report.add(
                "error",
                f"position-{kind}",
                f"modules {list(ids)} are a {kind} between {name_a} and {name_b}: "
                f"each sits where the other file has the next one ({chain})",
                ids,
                name_a,
            )


def _layout_vs_3d(layout, centres_3d: dict[int, np.ndarray], name_3d, report):
    """Distances in the layout vs in 3D; misplaced modules, diagnosed as swaps where possible."""
    ids = [m for m in layout.module_ids if int(m) in centres_3d]
    if len(ids) < 3:
        return set()
    by_id = layout.by_id()
    centres_gui = np.array([by_id[m].xy for m in ids])
    c3 = np.array([centres_3d[int(m)] for m in ids])
    bad = misplaced_modules(centres_gui, c3)
    suspects = [int(m) for m, b in zip(ids, bad, strict=False) if b]
    if not suspects:
        return set()
    # A swap in 3D: exchanging the two modules' 3D centres makes their layout edges intact.
    found = set()
    for size in (2, 3):
        for combo in permutations(suspects, size):
            if any(c in found for c in combo) or combo[0] != min(combo):
                continue
            trial = dict(centres_3d)
            for a, b in zip(combo, combo[1:] + combo[:1], strict=False):
                trial[b] = centres_3d[a]
            c3t = np.array([trial[int(m)] for m in ids])
            if not misplaced_modules(centres_gui, c3t)[[ids.index(c) for c in combo]].any():
                kind = "swap" if size == 2 else "permutation"
                report.add(
                    "error",
                    f"layout-{kind}",
                    f"modules {list(combo)} sit in {name_3d} where the layout puts "
                    f"each other: a {kind} of modules (in the layout or in {name_3d})",
                    combo,
                    _name(layout),
                )
                found.update(combo)
    rest = [m for m in suspects if m not in found]
    if rest:
        report.add(
            "error",
            "layout-position",
            f"{len(rest)} module(s) are not where the layout puts them relative to their "
            f"neighbours in {name_3d}",
            rest,
            _name(layout),
        )
    return set(suspects)


def _orientation_vs_layout(layout, fits, name_3d, report, skip: set[int]):
    """Each module's fitted pad angle vs the angle the layout predicts from its neighbours."""
    frames = {m: f.T_frame_module for m, f in fits.items() if not f.collapsed}
    by_id = layout.by_id()
    frames = {m: T for m, T in frames.items() if m in by_id}
    if len(frames) < 2:
        return
    predicted = model_from_module_frames(layout, frames, "check", source=name_3d)
    rotated: dict[int, list[int]] = {}
    flag_wrong = []
    for module, placement in predicted.placements.items():
        if module in skip or placement.n_neighbours == 0:
            continue
        if placement.mirrored:
            flag_wrong.append(module)
            continue
        fitted = frames[module]
        x_pred = fitted[:3, :3].T @ placement.T_frame_module[:3, 0]
        delta = np.degrees(np.arctan2(x_pred[1], x_pred[0]))
        if abs(delta) > ANGLE_DEG:
            # Whole multiples of 60 degrees are what wrong .ini rows look like; say so.
            nearest = int(round(delta / 60.0)) * 60
            label = nearest if abs(delta - nearest) <= ANGLE_DEG else int(round(delta))
            rotated.setdefault(label, []).append(module)
    if flag_wrong:
        report.add(
            "error",
            "mirror-flag",
            f"{len(flag_wrong)} module(s): the mirror flag in {layout.path.name} disagrees "
            f"with how the layout shows the part; {name_3d} has them unmirrored",
            flag_wrong,
            _name(layout),
        )
    checked = sum(1 for m, p in predicted.placements.items() if m not in skip and p.n_neighbours)
    for angle, modules in sorted(rotated.items()):
        if len(modules) > checked / 2:
            report.add(
                "warning",
                "orientation-convention",
                f"{len(modules)} of {checked} modules of {name_3d} are rotated by "
                f"{angle:+d} degrees from {layout.path.name}: a different convention "
                "rather than wrong rows",
                modules,
                _name(layout),
            )
        else:
            report.add(
                "error",
                "orientation",
                f"{len(modules)} module(s) of {name_3d} are rotated by {angle:+d} degrees "
                f"from the orientation in {layout.path.name}",
                modules,
                _name(layout),
            )


def lint(
    layout: SkinLayout | None = None,
    positions: PositionsFile | None = None,
    positions_model: SkinModel | None = None,
    frames: dict[int, np.ndarray] | None = None,
    frames_name: str = "URDF frames",
    mesh=None,
) -> LintReport:
    """Run every check that the given sources allow. ``frames``: module id -> T_link_module;
    ``mesh``: the link's trimesh (in the positions file's frame) to tell outward from inward."""
    report = LintReport()
    fits = {}
    if layout is not None:
        lint_layout(layout, report)
    if positions is not None:
        if positions_model is None:
            from skincal.model.builders import model_from_positions

            positions_model = model_from_positions(positions, layout, mesh)
        fits = lint_positions(positions, positions_model, report, layout, mesh)
    pos_name = _name(positions) if positions is not None else ""
    file_centres = {m: f.T_frame_module[:3, 3] for m, f in fits.items() if not f.collapsed}
    if layout is not None and positions is not None:
        _sets_differ(layout.module_ids, positions.module_ids, layout.path.name, pos_name, report)
        misplaced = _layout_vs_3d(layout, file_centres, pos_name, report)
        # modules already found misplaced or mirrored are not judged again on their angle
        mirrored = {m for m, f in fits.items() if f.mirrored}
        _orientation_vs_layout(layout, fits, pos_name, report, skip=misplaced | mirrored)
    if frames:
        frame_centres = {m: T[:3, 3] for m, T in frames.items()}
        if layout is not None:
            _sets_differ(layout.module_ids, list(frames), layout.path.name, frames_name, report)
            _layout_vs_3d(layout, frame_centres, frames_name, report)
        if positions is not None:
            _sets_differ(positions.module_ids, list(frames), pos_name, frames_name, report)
            _report_positions_disagreement(
                file_centres, frame_centres, pos_name, frames_name, report
            )
            for m in sorted(set(file_centres) & set(frames)):
                cosine = np.clip(np.dot(fits[m].T_frame_module[:3, 2], frames[m][:3, 2]), -1, 1)
                angle = np.degrees(np.arccos(cosine))
                if angle > NORMAL_DEG:
                    report.add(
                        "warning",
                        "normal-mismatch",
                        f"module {m}: normal differs by {angle:.0f} degrees from {frames_name}",
                        (m,),
                        pos_name,
                    )
    return report
