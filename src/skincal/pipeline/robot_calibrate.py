"""``skincal robot calibrate``: every part of a plan (``pipeline.robot_plan``) calibrated over
processes into one calibration folder, as the robot's own lays it out:

- ``DIR/positions/<part>.txt`` with its sidecars (``.taxels.csv``, ``.views.json``);
- ``DIR/report/<part>/report.html`` per part and ``DIR/report/index.html`` for the robot;
- ``DIR/state/<part>.json``: what each part was calibrated from (a digest of its inputs'
  content), its outcome and numbers, so that a rerun skips the parts already done with the
  same inputs;
- ``DIR/summary.json``: every part's outcome.

A part that fails is reported with its error and the others go on.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from skincal.errors import SkincalError
from skincal.pipeline.robot_plan import PartPlan, RobotPlan, read_plan

DONE, RESUMED, FAILED = "done", "resumed", "failed"


@dataclass
class PartOutcome:
    """One part of a robot calibration: ``status`` done, resumed (done before with the same
    inputs) or failed (``error`` says why); ``numbers`` the calibration's (taxels, modules,
    anchor); ``comparison`` its summary against the plan's reference, if any."""

    name: str
    link: str
    status: str
    seconds: float
    error: str | None = None
    numbers: dict = field(default_factory=dict)
    comparison: dict | None = None
    inputs: str = ""

    def to_json(self) -> dict:
        return dict(self.__dict__)

    @classmethod
    def from_json(cls, data: dict) -> PartOutcome:
        return cls(**{k: data[k] for k in cls.__dataclass_fields__ if k in data})


def positions_path(out: Path, name: str) -> Path:
    return Path(out) / "positions" / f"{name}.txt"


def state_path(out: Path, name: str) -> Path:
    return Path(out) / "state" / f"{name}.json"


def inputs_digest(plan: RobotPlan, part: PartPlan) -> str:
    """A SHA-256 over the part's plan entry, the robot it names and the content of every
    file it reads (a folder: its files, by relative name): the same digest, the same
    result."""
    digest = hashlib.sha256()
    entry = part.to_json()
    entry.update(robot=plan.robot, urdf=None if plan.urdf is None else str(plan.urdf))
    entry.pop("reference", None)  # checked against, not calibrated from
    digest.update(json.dumps(entry, sort_keys=True).encode())
    paths = list(part.inputs()) + ([plan.urdf] if plan.urdf is not None else [])
    for path in paths:
        files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
        for f in files:
            digest.update(str(f.relative_to(path) if path.is_dir() else f.name).encode())
            with f.open("rb") as stream:
                for block in iter(lambda: stream.read(1 << 20), b""):
                    digest.update(block)
    return digest.hexdigest()


def _resumed(out: Path, part: PartPlan, digest: str) -> PartOutcome | None:
    """The part's earlier outcome when it was done with the same inputs and its positions
    file is still there; else None."""
    path = state_path(out, part.name)
    if not path.is_file() or not positions_path(out, part.name).is_file():
        return None
    try:
        earlier = PartOutcome.from_json(json.loads(path.read_text(encoding="utf-8")))
    except (ValueError, TypeError, KeyError):
        return None  # a state file from elsewhere: calibrate again
    if earlier.inputs != digest or earlier.status not in (DONE, RESUMED):
        return None
    earlier.status = RESUMED
    return earlier


def calibrate_part(plan: RobotPlan, part: PartPlan, out: Path, digest: str) -> PartOutcome:
    """Calibrate one part into ``out`` (its positions file, sidecars and report) and compare
    it with its reference; a ``SkincalError`` becomes a failed outcome."""
    from skincal.pipeline.calibrate_jobs import CalibrateRequest, calibrate_job
    from skincal.report.calibration_report import calibration_summary

    start = time.perf_counter()
    result = positions_path(out, part.name)
    try:
        calibration = calibrate_job(
            CalibrateRequest(
                part.capture,
                part.ini,
                part.link,
                result,
                robot=plan.robot,
                urdf=plan.urdf,
                prior=part.prior,
                anchor=part.anchor,
                report=Path(out) / "report" / part.name,
                skin_thickness_m=None
                if part.skin_thickness_mm is None
                else part.skin_thickness_mm * 1e-3,
                weights=part.weights,
                markers=part.markers,
                origin_module=part.origin_module,
                method=part.method,
                detections=part.detections,
            )
        )
        summary = calibration_summary(calibration)
        numbers = {
            "taxels": summary["taxels"],
            "taxels_measured": summary["taxels_measured"],
            "modules_identified": summary["modules_identified"],
            "modules_seen": summary["modules_seen"],
            "anchor": summary["anchor"]["method"],
            "anchor_rms_mm": summary["anchor"]["rms_mm"],
            "timings_s": {k: round(v, 2) for k, v in calibration.timings.items()},
            "findings": list(calibration.findings),
        }
        comparison = _compared(result, part.reference)
    except SkincalError as exc:
        return PartOutcome(
            part.name, part.link, FAILED, time.perf_counter() - start, str(exc), inputs=digest
        )
    return PartOutcome(
        part.name,
        part.link,
        DONE,
        time.perf_counter() - start,
        numbers=numbers,
        comparison=comparison,
        inputs=digest,
    )


def _compared(result: Path, reference: Path | None) -> dict | None:
    """The result's comparison summary against ``reference`` (a twin's truth.json counts
    only the taxels its views saw)."""
    if reference is None:
        return None
    from skincal.pipeline.compare_jobs import compare_job

    truth = reference if reference.suffix.lower() == ".json" else None
    return compare_job(result, reference, truth)[1]


def _part_in_worker(plan: RobotPlan, part: PartPlan, out: Path, digest: str) -> dict:
    return calibrate_part(plan, part, out, digest).to_json()


def robot_calibrate_job(
    plan_path: str | Path, out: str | Path, jobs: int | None = None, say=None
) -> tuple[RobotPlan, list[PartOutcome]]:
    """Calibrate every part of the plan at ``plan_path`` into ``out`` over ``jobs`` processes
    (default: one per core, at most one per part), skipping the parts done before with the
    same inputs; then write ``out/summary.json`` and ``out/report/index.html``. Returns the
    plan and the outcomes in the plan's order."""
    from skincal.fileio import atomic_write_text

    plan = read_plan(plan_path)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SkincalError("the output must be a folder", path=out, field="--out")
    if jobs is not None and jobs < 1:
        raise SkincalError(f"expected at least 1 process, got {jobs}", field="--jobs")
    outcomes: dict[str, PartOutcome] = {}
    todo = []
    for part in plan.parts:
        digest = inputs_digest(plan, part)
        earlier = _resumed(out, part, digest)
        if earlier is not None:
            outcomes[part.name] = earlier
            _say(say, f"{part.name}: done before with the same inputs, skipped")
        else:
            todo.append((part, digest))
    for outcome in _run_parts(plan, todo, out, jobs, say):
        outcomes[outcome.name] = outcome
        atomic_write_text(state_path(out, outcome.name), json.dumps(outcome.to_json(), indent=1))
    ordered = [outcomes[p.name] for p in plan.parts]
    document = {"plan": str(plan.path), "parts": [o.to_json() for o in ordered]}
    atomic_write_text(out / "summary.json", json.dumps(document, indent=1))
    robot_report(plan, ordered, out)
    return plan, ordered


MESH_FACES = 2000  # per link in the robot report: its shape, at a tenth of a CAD mesh's size


def robot_report(plan: RobotPlan, outcomes: list[PartOutcome], out: Path) -> Path:
    """``out/report/index.html``: the parts' table and every calibrated taxel on the robot's
    meshes (``MESH_FACES`` faces per link), in the root frame at zero joint angles."""
    from skincal.model.urdf import RobotDescription
    from skincal.report.robot_report import write_robot_report

    robot = RobotDescription.load(robot=plan.robot, urdf=plan.urdf)
    taxels, rows = [], []
    for outcome in outcomes:
        rows.append(_report_row(outcome, out))
        if outcome.status == FAILED:
            continue
        part = next(p for p in plan.parts if p.name == outcome.name)
        try:
            taxels.append(_part_taxels(robot, part, positions_path(out, part.name)))
        except SkincalError as exc:  # a link the robot does not have: in the table only
            rows[-1]["error"] = f"not drawn on the robot: {exc}"
    title = f"skincal: {robot.name}, {len(outcomes)} skin parts"
    return write_robot_report(
        Path(out) / "report" / "index.html", title, rows, taxels, _link_meshes(robot)
    )


def _report_row(outcome: PartOutcome, out: Path) -> dict:
    n, c = outcome.numbers, outcome.comparison or {}
    row = {
        "part": outcome.name,
        "link": outcome.link,
        "status": outcome.status,
        "taxels": n.get("taxels", ""),
        "modules": n.get("modules_identified", ""),
        "anchor": n.get("anchor", ""),
        "anchor rms mm": n.get("anchor_rms_mm", ""),
        "coverage %": "" if not c else round(100 * c["coverage"], 1),
        "absolute mean mm": "" if not c else c["absolute"]["mean_mm"] or "",
        "shape mean mm": "" if not c else c["shape"]["mean_mm"] or "",
        "wrong ids": "" if not c else c["wrong_ids"],
        "s": round(outcome.seconds, 1),
        "error": outcome.error or "",
    }
    if outcome.status != FAILED and (Path(out) / "report" / outcome.name / "report.html").is_file():
        row["report"] = f"{outcome.name}/report.html"
    return row


def _part_taxels(robot, part: PartPlan, result: Path):
    """The part's calibrated taxels in the root frame, with their distance to the same ids
    of its reference (NaN without one)."""
    import numpy as np

    from skincal.geometry.transforms import apply_transform
    from skincal.pipeline.compare_jobs import read_taxels
    from skincal.report.robot_report import PartTaxels

    mine = read_taxels(result)
    error = np.full(len(mine.ids), np.nan)
    if part.reference is not None:
        theirs = read_taxels(part.reference)
        where = {int(t): i for i, t in enumerate(theirs.ids)}
        for row, t in enumerate(mine.ids):
            if int(t) in where:
                error[row] = 1e3 * np.linalg.norm(
                    mine.positions[row] - theirs.positions[where[int(t)]]
                )
    points_root = apply_transform(robot.T_root_link(part.link), mine.positions)
    return PartTaxels(part.name, points_root, mine.ids, error)


def _link_meshes(robot) -> list:
    """Every link's visual mesh, decimated, in the root frame at zero joint angles."""
    import numpy as np
    import open3d as o3d

    from skincal.geometry.transforms import apply_transform
    from skincal.report.robot_report import LinkMesh

    meshes = []
    for link in robot.link_names:
        try:
            mesh = robot.link_mesh(link)
        except SkincalError:
            continue  # a link without a visual mesh
        o3d_mesh = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(np.asarray(mesh.vertices, float)),
            o3d.utility.Vector3iVector(np.asarray(mesh.faces, np.int32)),
        )
        if len(mesh.faces) > MESH_FACES:
            o3d_mesh = o3d_mesh.simplify_quadric_decimation(MESH_FACES)
        vertices = apply_transform(robot.T_root_link(link), np.asarray(o3d_mesh.vertices))
        meshes.append(LinkMesh(link, vertices, np.asarray(o3d_mesh.triangles)))
    return meshes


def _run_parts(plan: RobotPlan, todo, out: Path, jobs: int | None, say):
    """Yield each part's outcome as it finishes (``pipeline.processes``)."""
    from skincal.pipeline.processes import in_processes

    if todo:
        _say(say, f"calibrating {len(todo)} part(s)")
    items = [(plan, part, out, digest) for part, digest in todo]
    for (_, part, _, digest), result, error in in_processes(_part_in_worker, items, jobs):
        if error is not None:  # not a SkincalError (those are outcomes): a bug or a dead worker
            outcome = PartOutcome(part.name, part.link, FAILED, 0.0, f"crashed: {error!r}")
        else:
            outcome = PartOutcome.from_json(result)
        outcome.inputs = outcome.inputs or digest
        _say(say, _line(outcome))
        yield outcome


def _line(outcome: PartOutcome) -> str:
    if outcome.status == FAILED:
        return f"{outcome.name}: FAILED: {outcome.error}"
    n = outcome.numbers
    text = (
        f"{outcome.name}: {n.get('taxels', 0)} taxels in {n.get('modules_identified', 0)} "
        f"modules, anchor {n.get('anchor', '?')}, {outcome.seconds:.1f} s"
    )
    c = outcome.comparison
    if c:
        text += (
            f"; against the reference: coverage {c['coverage']:.1%}, absolute mean "
            f"{c['absolute']['mean_mm'] or 0:.2f} mm, wrong ids {c['wrong_ids']}"
        )
    return text


def _say(say, text: str) -> None:
    if say is not None:
        say(text)
