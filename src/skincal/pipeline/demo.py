"""``skincal demo``: the embedded default, end to end on the project's own demo part (nothing
outside the repository is needed).

1. The model: the demo layout wrapped on its cylinder shell from module frames whose x axes
   are scrambled (as URDF frames' are); skincal resolves every in-plane angle from the layout
   and writes the positions file a CAD-based calibration would give (``model/``).
2. The twin renders an RGB-D capture of the part as mounted on this robot (every module
   remounted by about 2 mm), with ArUco markers stuck beside the skin and their centres in
   ``markers.csv`` as a motion-capture probe would give them (``capture/``).
3. ``calibrate``: detect, lift, register the views (no known poses), fuse, identify every taxel
   from the layout, anchor on the markers; positions file, sidecar and report
   (``calibration/``, ``calibration/report/report.html``).
4. ``compare`` with the twin's truth, and the CAD-like model against the same truth
   (``compare/report.html``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skincal.geometry.transforms import apply_transform
from skincal.model.builders import model_from_module_frames
from skincal.model.demo import (
    DEMO_FRAME,
    DEMO_RADIUS_M,
    demo_layout,
    demo_layout_path,
    demo_module_frames,
)
from skincal.pipeline.model_jobs import export_model
from skincal.report.model_plot import plot_model
from skincal.synth.twin import Variant

DEMO_SEED = 7  # a scene whose views see three of the four markers (6 did before 020fa30)
DEMO_REMOUNT = Variant(remount_mm=1.5, remount_deg=2.0)


def run_demo(out: str | Path, seed: int = DEMO_SEED) -> list[str]:
    """Run the demo into ``out``; returns the summary lines."""
    from skincal.pipeline.calibrate_jobs import CalibrateRequest, calibrate_job
    from skincal.pipeline.compare_jobs import compare_job
    from skincal.pipeline.synth_jobs import RenderSettings, SynthCaptureRequest, synth_capture

    out = Path(out)
    layout = demo_layout()
    rng = np.random.default_rng(seed)
    scrambled = {m: rng.uniform(-np.pi, np.pi) for m in layout.module_ids}
    frames = demo_module_frames(layout, x_axis_offsets_rad=scrambled)
    model = model_from_module_frames(layout, frames, DEMO_FRAME, source="demo shell frames")
    model_path, _ = export_model(model, layout, out / "model" / "demo_part.txt")
    plot_model(model, layout, out / "model" / "demo_part.png")
    angle_error = _model_error_mm(model, layout)

    capture = out / "capture"
    # this robot's skin is not quite where CAD says: every module remounted a little
    render = RenderSettings(views=3, seed=seed, style="default", variant=DEMO_REMOUNT, markers=4)
    truth = synth_capture(SynthCaptureRequest(capture, "demo", render=render))
    result_path = out / "calibration" / "demo_part.txt"
    calibration = calibrate_job(
        CalibrateRequest(
            capture,
            demo_layout_path(),
            DEMO_FRAME,
            result_path,
            markers=capture / "markers.csv",
            report=out / "calibration" / "report",
        )
    )
    _, summary = compare_job(
        result_path, capture / "truth.json", capture / "truth.json", out / "compare"
    )
    _, cad = compare_job(model_path, capture / "truth.json", capture / "truth.json")
    a, s = summary["absolute"], summary["shape"]
    return [
        f"skincal demo: part '{layout.name}' ({len(layout.modules)} modules, "
        f"{model.n_taxels} taxels) on a {DEMO_RADIUS_M * 1e3:.0f} mm cylinder",
        f"model: in-plane angles of {len(model.placements)} modules resolved from the layout "
        f"(frame x axes scrambled on purpose), max pad error {angle_error:.4f} mm "
        f"-> {model_path}",
        f"twin: {len(truth['frames'])} views 1280x720, {len(truth['markers'])} ArUco markers "
        f"-> {capture}",
        f"calibrate: {calibration.summary()}",
        f"  against the truth ({summary['reference']} taxels seen): coverage "
        f"{summary['coverage']:.1%}, absolute mean {a['mean_mm']:.2f} mm (p95 "
        f"{a['p95_mm']:.2f}), shape mean {s['mean_mm']:.2f} mm, wrong ids {summary['wrong_ids']}",
        f"  the model from module frames (what CAD gives) against the same truth: absolute "
        f"mean {cad['absolute']['mean_mm']:.2f} mm",
        f"wrote {result_path} (+ .taxels.csv), {out / 'calibration' / 'report' / 'report.html'}, "
        f"{out / 'compare' / 'report.html'}",
    ]


def _model_error_mm(model, layout) -> float:
    """Max pad distance of ``model`` from the exact construction (true frames + layout), mm."""
    truth_frames = demo_module_frames(layout)
    errors = []
    for sensor in layout.modules:
        offsets = sensor.pads_gui() - sensor.xy
        exact = apply_transform(
            truth_frames[sensor.module_id],
            np.c_[offsets * sensor.geometry.gui_unit_m, np.zeros(len(offsets))],
        )
        rows = model.module_rows(sensor.module_id)
        errors.append(np.linalg.norm(model.positions[rows] - exact, axis=1))
    return float(np.concatenate(errors).max() * 1e3)
