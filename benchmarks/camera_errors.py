"""What a real camera's errors do to a calibration: the same twin scenes, calibrated as written
exactly and as a camera with one error at a time would write them.

    .venv/bin/python benchmarks/camera_errors.py [--seeds 3] [--seed-base 700000] \
        [--case prior|layout] [--depth-scale auto,pitch,given] [--conditions NAME,...] \
        --out benchmarks/results/camera_errors.json

``--case prior``: the right lower leg, remounted (1.5 mm, 2 degrees rms per module),
calibrated with ``--prior urdf``; ``--case layout``: the left upper leg from its layout only,
anchored on the link's mesh. 3 views of 1280x720, ``lab`` style, the shipped detector, views
registered from the images; compared with the twin's truth over the taxels seen at incidence
<= 60 degrees (``compare --ids-from``). ``--depth-scale``: each scene calibrated once per
choice of ``calibrate --depth-scale`` (``model.metric_scale``: corrected by the pads' pitch
when clearly off, always, never).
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

CASES = {  # part, link, prior, remounting
    "prior": ("right_leg_lower", "r_lower_leg", "urdf", Variant(remount_mm=1.5, remount_deg=2.0)),
    "layout": ("left_leg_upper", "l_upper_leg", None, Variant()),
}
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


def run_condition(scene: Path, errors: CameraErrors, work: Path, case, depth_scale: str) -> dict:
    from skincal.model.urdf import find_icub_data

    part, link, prior, _ = case
    ini = find_icub_data() / "skinGui" / f"{part}.ini"
    capture = work / "capture"
    truth = (scene / "truth.json").read_bytes()
    write_capture(
        with_camera_errors(read_capture(scene), errors), capture, False, extra={"truth.json": truth}
    )
    out = work / "result.txt"
    start = time.perf_counter()
    request = CalibrateRequest(
        capture, ini, link, out, prior=prior, adapt=False, depth_scale=depth_scale
    )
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
        "corrected_by": calibration.depth_factor,
        "seconds": round(seconds, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seed-base", type=int, default=700_000)
    parser.add_argument("--case", choices=sorted(CASES), default="prior")
    parser.add_argument("--depth-scale", default="auto", help="comma-separated choices")
    parser.add_argument("--conditions", default=",".join(CONDITIONS), help="comma-separated")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    case = CASES[args.case]
    choices = args.depth_scale.split(",")
    conditions = {name: CONDITIONS[name] for name in args.conditions.split(",")}
    rows = {(name, choice): [] for name in conditions for choice in choices}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.seeds):
            seed = args.seed_base + k
            scene = Path(tmp) / f"scene_{seed}"
            render = RenderSettings(views=3, seed=seed, style="lab", variant=case[3])
            synth_capture(SynthCaptureRequest(scene, case[0], render=render))
            for (name, choice), runs in rows.items():
                errors = conditions[name]
                work = Path(tmp) / f"{seed}_{len(runs)}_{abs(hash((name, choice)))}"
                runs.append({"seed": seed, **run_condition(scene, errors, work, case, choice)})
                print(f"{seed} {name} ({choice}): {runs[-1]}", flush=True)
    print(
        "| camera | --depth-scale | coverage % | wrong ids | absolute mean mm | shape mean mm "
        "| depth scale read from the pads' pitch (corrected?) | s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    table = {}
    for (name, choice), runs in rows.items():
        mean = {key: float(np.mean([r[key] for r in runs])) for key in runs[0] if key != "seed"}
        spread = {
            key: (min(r[key] for r in runs), max(r[key] for r in runs))
            for key in ("absolute_mean_mm", "shape_mean_mm")
        }
        table[f"{name} ({choice})"] = {"mean": mean, "range": spread, "runs": runs}
        a, s = spread["absolute_mean_mm"], spread["shape_mean_mm"]
        read = " ".join(
            format(r["pitch_scale"], ".4f") + ("*" if r["corrected_by"] != 1.0 else "")
            for r in runs
        )
        print(
            f"| {name} | {choice} | {100 * mean['coverage']:.1f} | "
            f"{sum(r['wrong_ids'] for r in runs)} | "
            f"{mean['absolute_mean_mm']:.2f} ({a[0]:.2f}-{a[1]:.2f}) | "
            f"{mean['shape_mean_mm']:.2f} ({s[0]:.2f}-{s[1]:.2f}) | {read} | "
            f"{mean['seconds']:.0f} |"
        )
    if args.out:
        args.out.write_text(
            json.dumps(
                {
                    "part": case[0],
                    "prior": case[2],
                    "seeds": [args.seed_base + k for k in range(args.seeds)],
                    "conditions": table,
                },
                indent=1,
            )
        )


if __name__ == "__main__":
    main()
