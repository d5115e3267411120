"""What a real camera's errors do to a calibration: the same twin scenes, calibrated as written
exactly and as a camera with one error at a time would write them.

    .venv/bin/python benchmarks/camera_errors.py [--seeds 3] [--seed-base 700000] \
        --out benchmarks/results/camera_errors.json

The right lower leg, remounted (1.5 mm, 2 degrees rms per module), 3 views of 1280x720,
``lab`` style, calibrated with ``--prior urdf`` and the shipped detector, then compared with the
twin's truth over the taxels seen at incidence <= 60 degrees (``compare --ids-from``).
Errors (``synth.camera_errors``): depth scale +-1 %, depth shifted 2 px against colour, focal
length +1 %, a smooth depth warp of up to 1 mm, a lens (brown_conrady k1 -0.12, k2 0.05: 14 px
at the corners) with its coefficients in intrinsic.json, and the same lens left undeclared.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from skincal.capture import read_capture, write_capture
from skincal.pipeline.calibrate_jobs import CalibrateRequest, calibrate_job
from skincal.pipeline.compare_jobs import compare_job
from skincal.pipeline.synth_jobs import RenderSettings, SynthCaptureRequest, Variant, synth_capture
from skincal.synth.camera_errors import CameraErrors, with_camera_errors

PART, LINK = "right_leg_lower", "r_lower_leg"
LENS = (-0.12, 0.05, 0.0, 0.0, 0.0)
CONDITIONS = {
    "exact": CameraErrors(),
    "depth scale +1 %": CameraErrors(depth_scale_error=0.01),
    "depth scale -1 %": CameraErrors(depth_scale_error=-0.01),
    "depth 2 px off colour": CameraErrors(depth_shift_px=(2.0, 0.0)),
    "focal length +1 %": CameraErrors(focal_error=0.01),
    "depth warp, 1 mm": CameraErrors(depth_warp_mm=1.0),
    "lens, declared": CameraErrors(lens=LENS),
    "lens, undeclared": CameraErrors(lens=LENS, declare_lens=False),
}


def run_condition(scene: Path, errors: CameraErrors, work: Path, ini: Path) -> dict:
    capture = work / "capture"
    truth = (scene / "truth.json").read_bytes()
    write_capture(
        with_camera_errors(read_capture(scene), errors), capture, True, extra={"truth.json": truth}
    )
    out = work / "result.txt"
    start = time.perf_counter()
    request = CalibrateRequest(capture, ini, LINK, out, prior="urdf", adapt=False)
    calibration = calibrate_job(request)
    seconds = time.perf_counter() - start
    comparison, summary = compare_job(out, capture / "truth.json", ids_from=capture / "truth.json")
    return {
        "coverage": summary["coverage"],
        "wrong_ids": summary["wrong_ids"],
        "absolute_mean_mm": summary["absolute"]["mean_mm"],
        "shape_mean_mm": summary["shape"]["mean_mm"],
        "measured": int((calibration.model.sources == "measured").sum()),
        # the depth scale the pads' pitch reads (model.metric_scale); true: 1 + the error
        "pitch_scale": calibration.metric_scale.scale,
        "pitch_scale_se": calibration.metric_scale.std_error,
        "seconds": round(seconds, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seed-base", type=int, default=700_000)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    from skincal.model.urdf import find_icub_data

    ini = find_icub_data() / "skinGui" / f"{PART}.ini"
    rows = {name: [] for name in CONDITIONS}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.seeds):
            seed = args.seed_base + k
            scene = Path(tmp) / f"scene_{seed}"
            variant = Variant(remount_mm=1.5, remount_deg=2.0)
            render = RenderSettings(views=3, seed=seed, style="lab", variant=variant)
            synth_capture(SynthCaptureRequest(scene, PART, render=render, write_poses=True))
            for name, errors in CONDITIONS.items():
                work = Path(tmp) / f"{seed}_{len(rows[name])}_{abs(hash(name))}"
                rows[name].append({"seed": seed, **run_condition(scene, errors, work, ini)})
                r = rows[name][-1]
                print(f"{seed} {name}: {r}", flush=True)
    print(
        "| camera | coverage % | wrong ids | absolute mean mm | shape mean mm "
        "| depth scale read from the pads' pitch | s |"
    )
    print("|---|---|---|---|---|---|---|")
    table = {}
    for name, runs in rows.items():
        mean = {key: float(np.mean([r[key] for r in runs])) for key in runs[0] if key != "seed"}
        spread = {
            key: (min(r[key] for r in runs), max(r[key] for r in runs))
            for key in ("absolute_mean_mm", "shape_mean_mm")
        }
        table[name] = {"mean": mean, "range": spread, "runs": runs}
        a, s = spread["absolute_mean_mm"], spread["shape_mean_mm"]
        print(
            f"| {name} | {100 * mean['coverage']:.1f} | {sum(r['wrong_ids'] for r in runs)} | "
            f"{mean['absolute_mean_mm']:.2f} ({a[0]:.2f}-{a[1]:.2f}) | "
            f"{mean['shape_mean_mm']:.2f} ({s[0]:.2f}-{s[1]:.2f}) | "
            f"{' '.join(format(r['pitch_scale'], '.4f') for r in runs)} | "
            f"{mean['seconds']:.0f} |"
        )
    if args.out:
        args.out.write_text(
            json.dumps(
                {
                    "part": PART,
                    "seeds": [args.seed_base + k for k in range(args.seeds)],
                    "conditions": table,
                },
                indent=1,
            )
        )


if __name__ == "__main__":
    main()
