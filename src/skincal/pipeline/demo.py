"""``skincal demo``: the embedded default, on the project's own demo part (no ../shared).

Until calibration lands, the demo runs the stages that exist, each measured against truth:
the model (the demo layout wrapped on its cylinder shell, module frames given with scrambled x
axes as URDF frames are; skincal resolves every in-plane angle from the layout, writes the
positions file and sidecar, lints and plots them), then the twin (a rendered RGB-D capture of
the part) and the detector (taxels found in every view, compared with the twin's truth).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skincal.geometry.transforms import apply_transform
from skincal.model.builders import model_from_module_frames, model_from_positions
from skincal.model.demo import DEMO_FRAME, DEMO_RADIUS_M, demo_layout, demo_module_frames
from skincal.model.lint import lint
from skincal.model.positions import read_positions
from skincal.pipeline.model_jobs import export_model
from skincal.report.model_plot import plot_model


def run_demo(out: str | Path, seed: int = 7) -> list[str]:
    """Run the demo into ``out``; returns the summary lines."""
    out = Path(out)
    layout = demo_layout()
    rng = np.random.default_rng(seed)
    scrambled = {m: rng.uniform(-np.pi, np.pi) for m in layout.module_ids}
    frames = demo_module_frames(layout, x_axis_offsets_rad=scrambled)
    model = model_from_module_frames(layout, frames, DEMO_FRAME, source="demo shell frames")
    positions_path, sidecar = export_model(model, layout, out / "demo_part.txt")
    plot_model(model, layout, out / "demo_part.png")
    plot_model(model, layout, out / "demo_part.html")

    # Truth: the same frames with their true x axes (layout x around the shell).
    truth_frames = demo_module_frames(layout)
    errors = []
    for sensor in layout.modules:
        offsets = sensor.pads_gui() - sensor.xy
        truth = apply_transform(
            truth_frames[sensor.module_id],
            np.c_[offsets * sensor.geometry.gui_unit_m, np.zeros(len(offsets))],
        )
        rows = model.module_rows(sensor.module_id)
        errors.append(np.linalg.norm(model.positions[rows] - truth, axis=1))
    errors_mm = np.concatenate(errors) * 1e3
    report = lint(
        layout,
        read_positions(positions_path),
        model_from_positions(read_positions(positions_path), layout),
    )
    serious = [f for f in report.findings if f.severity.value == "error"]
    detection = _detect_on_twin(out, seed)
    return [
        f"skincal demo: part '{layout.name}' ({len(layout.modules)} modules, "
        f"{model.n_taxels} taxels) on a {DEMO_RADIUS_M * 1e3:.0f} mm cylinder shell",
        f"in-plane angles resolved from the layout for {len(model.placements)} modules "
        "(frame x axes scrambled on purpose)",
        f"pad error vs the exact construction: max {errors_mm.max():.4f} mm, "
        f"median {np.median(errors_mm):.4f} mm",
        f"lint of the written file against the layout: {len(serious)} error(s)",
        f"wrote {positions_path}, {sidecar}, {out / 'demo_part.png'}, {out / 'demo_part.html'}",
        f"twin capture: {detection['views']} views 1280x720 in {out / 'capture'}; detector: "
        f"recall {detection['recall']:.3f}, precision {detection['precision']:.3f}, median "
        f"centre error {detection['error_px']:.2f} px ({out / 'detections'})",
        "calibration from the images (lift, fuse, identify, anchor) is not built yet: "
        "see the issues",
    ]


def _detect_on_twin(out: Path, seed: int) -> dict:
    from skincal.pipeline.detect_jobs import detect_job, evaluate_frame
    from skincal.pipeline.synth_jobs import synth_capture

    truth = synth_capture(out / "capture", "demo", views=2, seed=seed, style="lab")
    detect_job([out / "capture"], out / "detections")
    totals = np.zeros(4)
    errors = []
    for index, seen in enumerate(truth["frames"]):
        rows = (out / "detections" / f"{index:06d}.csv").read_text().splitlines()[1:]
        uv = np.array([[float(v) for v in r.split(",")[:2]] for r in rows if r.endswith("taxel")])
        *counts, frame_errors = evaluate_frame(uv.reshape(-1, 2), seen)
        totals += counts
        errors += frame_errors
    hits, good, matched_any, found = totals
    return {
        "views": len(truth["frames"]),
        "recall": hits / max(1, good),
        "precision": matched_any / max(1, found),
        "error_px": float(np.median(errors)) if errors else float("nan"),
    }
