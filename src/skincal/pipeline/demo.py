"""``skincal demo``: the embedded default, on the project's own demo part (no ../shared).

Until the image pipeline lands (twin, detector, calibrate), the demo runs the model stage end
to end: the demo layout is wrapped on its cylinder shell; module frames are given with
scrambled x axes (as URDF frames are: only the normal and centre can be trusted); skincal
resolves every module's in-plane angle from the layout, writes the positions file and sidecar,
lints it against the layout, plots it, and measures the result against the exact construction.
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
    return [
        f"skincal demo: part '{layout.name}' ({len(layout.modules)} modules, "
        f"{model.n_taxels} taxels) on a {DEMO_RADIUS_M * 1e3:.0f} mm cylinder shell",
        f"in-plane angles resolved from the layout for {len(model.placements)} modules "
        "(frame x axes scrambled on purpose)",
        f"pad error vs the exact construction: max {errors_mm.max():.4f} mm, "
        f"median {np.median(errors_mm):.4f} mm",
        f"lint of the written file against the layout: {len(serious)} error(s)",
        f"wrote {positions_path}, {sidecar}, {out / 'demo_part.png'}, {out / 'demo_part.html'}",
        "calibration from RGB-D images (twin, detector, calibrate) is not built yet: "
        "see the issues",
    ]
