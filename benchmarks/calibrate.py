"""Calibration benchmark on twin scenes never used for tuning, side by side with baselines.

    .venv/bin/python benchmarks/calibrate.py [--seeds 2] [--seed-base 90000] [--widened]
        [--out benchmarks/results/calibrate.json]

Cases (3 views, 1280x720, seeds from 90 000 on, never looked at while tuning; the held-out
``mixed`` style and ``default``):
- right lower leg with ``--prior urdf``, as mounted and remounted (every module shifted and
  turned in plane, so the truth differs from every reference file by about 2 mm);
- upper legs and left lower leg from the 2D layout only, anchored on the link's CAD mesh;
- the forearms (no target in the issue): the right one remounted with ``--prior urdf``, the
  left one from the layout only.
Rows per scene: skincal (all views), skincal on the reference view only, the oracle (skincal
with the twin's true pixels of the visible taxels plus 0.4 px of noise in place of the
detector: everything after detection, apart from detection), the prior alone (the URDF
model, what CAD gives), and nearest-neighbour ids after rigid ICP of the fused taxels onto
the prior. Metrics against the twin's truth over the taxels seen at incidence <= 60 degrees:
coverage, absolute error in the link frame, shape error after the best rigid fit, wrong ids
(shape error above half the pad pitch), and the calibration's wall time on this machine.
``--widened`` draws every scene's skin thickness and camera errors (``widened_draw``): the
calibration is told the thickness (as a user who measured it would be), not the errors.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import torch

from skincal.detect.detector import TaxelDetector
from skincal.errors import SkincalError
from skincal.evaluate.compare import compare
from skincal.identify.prior import nearest_prior_rows, prior_index, register_to_prior
from skincal.model.builders import model_from_urdf
from skincal.model.urdf import RobotDescription, find_icub_data
from skincal.pipeline.calibrate_jobs import PartInputs, calibrate
from skincal.synth.parts import PARTS, load_part
from skincal.synth.twin import RenderSettings, Variant, render_capture

REMOUNT = Variant(remount_mm=1.6, remount_deg=2.0)
CASES = (
    ("right_leg_lower", "urdf", Variant()),
    ("right_leg_lower", "urdf", REMOUNT),
    ("left_leg_upper", None, Variant()),
    ("right_leg_upper", None, Variant()),
    ("left_leg_lower", None, Variant()),
    # the forearms (no target in the issue; appended, so the cases above keep their seeds):
    # their twin modules are the URDF's frames, so the prior is only wrong when remounted
    ("right_forearm", "urdf", REMOUNT),
    ("left_forearm", None, Variant()),
)
STYLES = ("mixed", "default")
# Scenes from 70 000 on were looked at while developing (tuning); the reported numbers come
# from these, rendered for the final run only.
SEED_BASE = 90_000


ORACLE_NOISE_PX = 0.4


def widened_draw(rng: np.random.Generator):
    """One draw of the widened twin (``--widened``): the skin 0-2 mm above the shell (below
    0.2 mm: painted on its facets), and a camera with its depth scale off by up to 1 %, its
    depth up to 2 px off its colour, its focal length off by up to 1 %, a smooth depth warp up
    to 1 mm and a Brown-Conrady lens whose coefficients it declares. Returns (skin thickness
    in mm, ``synth.camera_errors.CameraErrors``)."""
    from skincal.synth.camera_errors import CameraErrors

    thickness = float(rng.uniform(0.0, 2.0))
    errors = CameraErrors(
        depth_scale_error=float(rng.uniform(-0.01, 0.01)),
        depth_shift_px=tuple(float(v) for v in rng.uniform(-2.0, 2.0, 2)),
        focal_error=float(rng.uniform(-0.01, 0.01)),
        lens=(float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.05, 0.05)), 0.0, 0.0, 0.0),
        depth_warp_mm=float(rng.uniform(0.0, 1.0)),
        seed=int(rng.integers(1 << 31)),
    )
    return (0.0 if thickness < 0.2 else thickness), errors


def rendered_scene(part, variant, seed: int, style: str, widened: bool):
    """(capture as calibrate reads it, truth, the skin thickness in metres a user who
    measured it would give, or None; the widened draw as JSON, or None)."""
    from dataclasses import replace

    from skincal.capture.distortion import undistorted
    from skincal.synth.camera_errors import with_camera_errors

    if not widened:
        capture, truth, _ = render_capture(
            part, RenderSettings(3, (1280, 720), seed, style, variant)
        )
        return capture, truth, None, None
    thickness_mm, errors = widened_draw(np.random.default_rng([seed, 24]))
    variant = replace(variant, skin_thickness_mm=thickness_mm)
    capture, truth, _ = render_capture(part, RenderSettings(3, (1280, 720), seed, style, variant))
    # as a capture folder is read: the declared lens undone onto the pinhole camera
    capture = undistorted(with_camera_errors(capture, errors))
    drawn = {"skin_thickness_mm": thickness_mm, **errors.to_json()}
    return capture, truth, thickness_mm * 1e-3, drawn


def oracle_detections(capture, truth, seed: int):
    """``FrameDetections``: the twin's visible taxels of each frame (truth pixels plus
    ``ORACLE_NOISE_PX`` of noise)."""
    from skincal.detect.detector import Detections, FrameDetections

    rng = np.random.default_rng(seed)
    found = []
    for frame in truth["frames"]:
        uv = np.array([[v["u"], v["v"]] for v in frame["visible"]]).reshape(-1, 2)
        uv = uv + rng.normal(0, ORACLE_NOISE_PX, uv.shape)
        found.append(Detections(uv, np.ones(len(uv)), np.full(len(uv), "taxel")))
    return FrameDetections([f.color for f in capture.frames], found)


def calibrated_row(base, method, capture, inputs, detector, seen_ids, seen_points):
    """``base`` and the metrics of ``capture`` calibrated with ``detector`` from ``inputs``
    (``PartInputs``), timed; a failure is a row that says why."""
    start = time.perf_counter()
    try:
        result = calibrate(capture, inputs, detector)
    except SkincalError as exc:
        return dict(base, method=method, anchor=f"failed: {exc}")
    seconds = time.perf_counter() - start
    m = result.model.taxels()
    row = dict(base, method=method, anchor=result.anchor.method)
    row.update(metrics(m.taxel_ids, m.positions, seen_ids, seen_points, seconds))
    return row


def truth_arrays(truth):
    seen = {v["id"] for f in truth["frames"] for v in f["visible"] if v["incidence_deg"] <= 60.0}
    ids = np.array([t["id"] for t in truth["taxels"]])
    points = np.array([t["p_link"] for t in truth["taxels"]])
    keep = np.isin(ids, sorted(seen))
    return ids[keep], points[keep], ids, points


def metrics(ids, points, truth_ids, truth_points, seconds=None, normals=None, truth=None):
    c = compare(ids, points, truth_ids, truth_points)
    s = c.summary()
    normal_deg = None
    if normals is not None and truth is not None:
        by_id = {t["id"]: np.array(t["n_link"]) for t in truth["taxels"]}
        common = [k for k, i in enumerate(ids) if int(i) in by_id]
        n_true = np.array([by_id[int(ids[k])] for k in common])
        cosine = np.clip(np.sum(normals[common] * n_true, axis=1), -1.0, 1.0)
        normal_deg = float(np.median(np.degrees(np.arccos(cosine))))
    return {
        "coverage": s["coverage"],
        "abs_mean_mm": s["absolute"]["mean_mm"],
        "abs_p95_mm": s["absolute"]["p95_mm"],
        "shape_mean_mm": s["shape"]["mean_mm"],
        "wrong_ids": s["wrong_ids"],
        "wrong_id_fraction": s["wrong_id_fraction"],
        # a module turned or swapped: most of its taxels under wrong ids
        "modules_wrong": sum(2 * m["wrong_ids"] > m["taxels"] for m in c.per_module()),
        "normal_median_deg": normal_deg,
        "seconds": seconds,
    }


def nearest_neighbour_baseline(calibration, prior):
    """Ids of the fused taxels = nearest prior taxel after rigid ICP onto the prior."""
    import open3d as o3d

    fused = calibration.fused
    taxels = fused.kind == "taxel"
    start = register_to_prior(
        calibration.identification.modules, fused.points, fused.kind, prior
    ).T_prior_ref
    reg = o3d.pipelines.registration
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(fused.points[taxels]))
    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(prior.positions[~prior.thermal]))
    result = reg.registration_icp(
        source, target, 3e-3, start, reg.TransformationEstimationPointToPoint()
    )
    T = np.asarray(result.transformation)
    rows, _ = nearest_prior_rows(
        fused.points[taxels], fused.kind[taxels], prior_index(prior), T, 1.0
    )
    points = fused.points[taxels] @ T[:3, :3].T + T[:3, 3]
    ids = prior.taxel_ids[rows]
    # one id, one point: the nearest observation keeps it
    order = np.argsort(np.linalg.norm(points - prior.positions[rows], axis=1))
    _, first = np.unique(ids[order], return_index=True)
    keep = order[first]
    return ids[keep], points[keep]


def reference_differences(truth_ids, truth_points, references) -> dict:
    """Mean distance of the truth from each reference file's same ids, mm."""
    out = {}
    for name, (ids, points) in references.items():
        c = compare(ids, points, truth_ids, truth_points)
        out[name] = c.summary()["absolute"]["mean_mm"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--seed-base", type=int, default=SEED_BASE, help="fresh scenes: a new base")
    parser.add_argument("--out", default="benchmarks/results/calibrate.json")
    parser.add_argument(
        "--widened",
        action="store_true",
        help="draw the skin's thickness and the camera's errors per scene (widened_draw)",
    )
    parser.add_argument(
        "--cases",
        default=None,
        help="only these parts, comma-separated (e.g. the layout-only ones)",
    )
    parser.add_argument(
        "--depth-scale",
        default="auto",
        choices=("auto", "pitch", "given"),
        help="calibrate --depth-scale: correct by the pads' pitch when clearly off, always, never",
    )
    parser.add_argument(
        "--only-skincal",
        action="store_true",
        help="the 3-view calibration only: no single view, oracle or prior baselines",
    )
    args = parser.parse_args()
    wanted = None if args.cases is None else set(args.cases.split(","))
    if wanted is not None and not wanted <= {name for name, _, _ in CASES}:
        parser.error(f"unknown case(s): {sorted(wanted - {n for n, _, _ in CASES})}")
    torch.set_num_threads(os.cpu_count() or 1)
    robot = RobotDescription.load()
    data = find_icub_data()
    detector = TaxelDetector.load()
    detector.detect(np.zeros((64, 64, 3), np.uint8))  # torch's one-off start-up
    rows = []
    for case_index, (name, prior_kind, variant) in enumerate(CASES):
        if wanted is not None and name not in wanted:
            continue
        part = load_part(name, robot)
        mesh = robot.link_mesh(part.link)
        prior = model_from_urdf(part.layout, robot, part.link) if prior_kind == "urdf" else None
        for k in range(args.seeds):
            seed = args.seed_base + 101 * case_index + k
            style = STYLES[k % len(STYLES)]
            capture, truth, thickness_m, drawn = rendered_scene(
                part, variant, seed, style, args.widened
            )
            inputs = PartInputs(
                part.layout,
                part.link,
                prior,
                mesh,
                skin_thickness_m=thickness_m,
                depth_scale=args.depth_scale,
            )
            for frame in capture.frames:
                frame.T_link_cam = None  # unknown camera poses: the views are registered
            seen_ids, seen_points, all_ids, all_points = truth_arrays(truth)
            label = f"{name}{' remounted' if variant.remount_mm else ''}"
            base = {
                "case": label,
                "seed": seed,
                "style": style,
                "prior": prior_kind or "none (2D layout)",
                "widened": drawn,
            }
            start = time.perf_counter()
            try:
                calibration = calibrate(capture, inputs, detector)
            except SkincalError as exc:  # a failure is a result: counted, never hidden
                rows.append(dict(base, method="skincal, 3 views", anchor=f"failed: {exc}"))
                print(f"{label} seed {seed} ({style}): FAILED {exc}", flush=True)
                continue
            seconds = time.perf_counter() - start
            model = calibration.model.taxels()
            row = dict(base, method="skincal, 3 views", anchor=calibration.anchor.method)
            row.update(
                metrics(
                    model.taxel_ids,
                    model.positions,
                    seen_ids,
                    seen_points,
                    seconds,
                    model.normals,
                    truth,
                )
            )
            row["findings"] = calibration.findings
            row["stage_seconds"] = calibration.timings
            if calibration.metric_scale is not None:
                row["depth_scale_read"] = calibration.metric_scale.scale
                row["depth_scale_corrected_by"] = calibration.depth_factor
            rows.append(row)
            if args.only_skincal:
                print(f"{label} seed {seed} ({style}): done", flush=True)
                continue
            one = type(capture)(capture.intrinsics, [capture.frames[calibration.reference_view]])
            for method, frames, source in (
                ("skincal, 1 view", one, detector),
                ("oracle (truth px + 0.4 px)", capture, oracle_detections(capture, truth, seed)),
            ):
                rows.append(
                    calibrated_row(base, method, frames, inputs, source, seen_ids, seen_points)
                )
            if prior is not None:
                p = prior.taxels()
                row = dict(base, method="prior alone (URDF)", anchor="-")
                row.update(metrics(p.taxel_ids, p.positions, seen_ids, seen_points))
                references = {"URDF model": (p.taxel_ids, p.positions)}
                if data is not None:
                    from skincal.model.positions import read_positions

                    spec = PARTS[name]
                    if spec.positions is not None:  # the forearms' files are in another frame
                        pf = read_positions(data / "positions" / spec.positions)
                        used = np.flatnonzero(pf.used_rows)
                        references["positions file"] = (used, pf.positions[used])
                row["truth_vs_references_mm"] = reference_differences(
                    all_ids, all_points, references
                )
                rows.append(row)
                ids, points = nearest_neighbour_baseline(calibration, prior)
                row = dict(base, method="nearest id after rigid ICP", anchor="ICP to prior")
                row.update(metrics(ids, points, seen_ids, seen_points))
                rows.append(row)
            print(f"{label} seed {seed} ({style}): done", flush=True)
    header = (
        "| case | seed | method | anchor | coverage | abs mean mm | abs p95 mm | shape mean mm "
        "| wrong ids | modules turned or swapped | normal err deg | s |"
    )
    lines = [header, "|" + "---|" * 12]

    def fmt(v, spec):
        return "-" if v is None else format(v, spec)

    for r in rows:
        lines.append(
            f"| {r['case']} ({r['style']}) | {r['seed']} | {r['method']} | {r['anchor']} | "
            f"{fmt(r.get('coverage'), '.1%')} | {fmt(r.get('abs_mean_mm'), '.2f')} | "
            f"{fmt(r.get('abs_p95_mm'), '.2f')} | {fmt(r.get('shape_mean_mm'), '.2f')} | "
            f"{r.get('wrong_ids', '-')} ({fmt(r.get('wrong_id_fraction'), '.1%')}) | "
            f"{r.get('modules_wrong', '-')} | {fmt(r.get('normal_median_deg'), '.1f')} | "
            f"{fmt(r.get('seconds'), '.1f')} |"
        )
    table = "\n".join(lines)
    print(table)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"rows": rows, "table": table}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
