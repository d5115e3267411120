"""A capture whose depth is clearly too long, or beside the colour, with no known poses: the
pads' pitch measures the scale (``model.metric_scale``), the silhouettes the offset
(``recon.alignment``), and the calibration corrects both; checked against the truth."""

import json

import numpy as np

from skincal.capture import read_capture, write_capture
from skincal.model.builders import model_from_module_frames
from skincal.model.demo import DEMO_FRAME, demo_layout, demo_layout_path, demo_module_frames
from skincal.pipeline.calibrate_jobs import CalibrateRequest, calibrate_job
from skincal.pipeline.compare_jobs import compare_job
from skincal.pipeline.model_jobs import export_model
from skincal.pipeline.synth_jobs import RenderSettings, SynthCaptureRequest, synth_capture
from skincal.synth.camera_errors import CameraErrors, with_camera_errors

ERROR = 0.05  # a depth unit 5 % off: far beyond the pitch's own error (PITCH_ACCURACY)


def calibrated(capture, prior, out, depth_scale="auto"):
    request = CalibrateRequest(
        capture,
        demo_layout_path(),
        "demo_link",
        out,
        prior=str(prior),
        adapt=False,
        report=out.with_suffix(""),
        depth_scale=depth_scale,
    )
    calibration = calibrate_job(request)
    summary = json.loads((out.with_suffix("") / "summary.json").read_text())
    _, compared = compare_job(out, capture / "truth.json")
    return calibration, summary, compared


def erred_capture(tmp_path, exact, name, errors):
    out = tmp_path / name
    erred = with_camera_errors(read_capture(exact), errors)
    write_capture(erred, out, False, extra={"truth.json": (exact / "truth.json").read_bytes()})
    return out


def demo_prior(tmp_path):
    layout = demo_layout()
    prior = tmp_path / "prior.txt"
    export_model(
        model_from_module_frames(layout, demo_module_frames(layout), DEMO_FRAME), layout, prior
    )
    return prior


def test_depth_two_pixels_beside_the_colour_is_found_and_moved_back_without_harm(tmp_path):
    exact = tmp_path / "exact"
    render = RenderSettings(views=3, resolution=(848, 480), seed=36, style="lab")
    synth_capture(SynthCaptureRequest(exact, "demo", render=render))
    beside = erred_capture(tmp_path, exact, "beside", CameraErrors(depth_shift_px=(2.0, 0.0)))
    prior = demo_prior(tmp_path)
    _, exact_summary, plain = calibrated(exact, prior, tmp_path / "exact.txt")
    _, summary, moved = calibrated(beside, prior, tmp_path / "beside.txt")
    offset = summary["depth_offset_px"]
    # (this scene's lights put the aligned capture's dv at +0.57 px: under REALIGN_PX)
    assert offset["realigned"] and round(offset["du"]) == 2 and abs(offset["dv"]) < 0.75
    assert not exact_summary["depth_offset_px"]["realigned"]
    assert moved["wrong_ids"] == 0
    assert moved["absolute"]["mean_mm"] <= plain["absolute"]["mean_mm"] + 0.02
    assert moved["shape"]["mean_mm"] <= plain["shape"]["mean_mm"] + 0.02


def test_a_depth_five_percent_long_is_measured_from_the_pitch_and_corrected(tmp_path):
    exact = tmp_path / "exact"
    render = RenderSettings(views=3, resolution=(848, 480), seed=36, style="lab")
    synth_capture(SynthCaptureRequest(exact, "demo", render=render))
    long = erred_capture(tmp_path, exact, "long", CameraErrors(depth_scale_error=ERROR))
    prior = demo_prior(tmp_path)
    _, exact_summary, plain = calibrated(exact, prior, tmp_path / "exact.txt")
    calibration, summary, corrected = calibrated(long, prior, tmp_path / "long.txt")
    _, _, uncorrected = calibrated(long, prior, tmp_path / "given.txt", depth_scale="given")

    measured = summary["depth_scale"]["measured"]
    # read to the pitch's own accuracy (1 %), the exact capture's reading too
    assert abs(measured - (1 + ERROR)) < 0.01
    assert abs(exact_summary["depth_scale"]["measured"] - 1.0) < 0.01
    assert np.isclose(summary["depth_scale"]["corrected_by"], 1 / measured)
    assert any("corrected (the skin scaled by" in f for f in calibration.findings)
    # corrected, the skin has the exact capture's shape; left as given, it is 5 % too large
    assert corrected["wrong_ids"] == 0
    assert corrected["shape"]["mean_mm"] <= plain["shape"]["mean_mm"] + 0.05
    assert uncorrected["shape"]["mean_mm"] > corrected["shape"]["mean_mm"] + 0.1
