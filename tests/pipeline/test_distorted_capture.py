"""A capture through a distorting lens, its coefficients in intrinsic.json, calibrates as well
as the pinhole capture of the same scene."""

import json

import cv2
import numpy as np
from typer.testing import CliRunner

from skincal.capture import Capture, Frame, read_capture, write_capture
from skincal.capture.types import LensDistortion
from skincal.cli.app import app
from skincal.model.demo import demo_layout_path
from skincal.pipeline.synth_jobs import RenderSettings, SynthCaptureRequest, synth_capture

LENS = (-0.3, 0.1, 0.001, -0.001, 0.0)  # brown_conrady: 20 px at the corners of 848x480


def through_the_lens(pinhole: Capture, coeffs) -> Capture:
    """The raw frames a lens with ``coeffs`` takes of the pinhole frames' scene."""
    K = pinhole.intrinsics
    u, v = np.meshgrid(np.arange(K.width, dtype=float), np.arange(K.height, dtype=float))
    raw = np.stack([u, v], -1).reshape(-1, 1, 2)
    seen = cv2.undistortPoints(raw, K.K, np.array(coeffs), P=K.K)
    seen = seen.reshape(K.height, K.width, 2).astype(np.float32)
    frames = [
        Frame(
            cv2.remap(f.color, seen[..., 0], seen[..., 1], cv2.INTER_LINEAR),
            cv2.remap(f.depth, seen[..., 0], seen[..., 1], cv2.INTER_NEAREST),
            f.name,
            f.T_link_cam,
        )
        for f in pinhole.frames
    ]
    return Capture(K, frames, "", LensDistortion("brown_conrady", tuple(coeffs)))


def calibrated(capture, out):
    runner = CliRunner()
    args = ["calibrate", capture, "--ini", demo_layout_path(), "--link", "demo_link"]
    done = runner.invoke(app, [str(a) for a in args + ["--no-adapt", "--out", out]])
    assert done.exit_code == 0, done.output
    compared = runner.invoke(app, ["compare", str(out), str(capture / "truth.json"), "--json"])
    return json.loads(compared.stdout)


def per_module_mean(results: list[dict]) -> list[float]:
    """Each result's absolute mean error over the modules every result calibrated, mm."""
    modules = [{m["module"]: m for m in r["per_module"]} for r in results]
    common = set.intersection(*(set(m) for m in modules))
    assert len(common) >= 8
    return [sum(m[k]["mean_mm"] for k in common) / len(common) for m in modules]


def test_a_distorted_capture_with_its_lens_calibrates_like_the_pinhole_one(tmp_path):
    pinhole = tmp_path / "pinhole"
    render = RenderSettings(views=2, resolution=(848, 480), seed=33, style="lab")
    synth_capture(SynthCaptureRequest(pinhole, "demo", render=render, write_poses=True))
    truth = {"truth.json": (pinhole / "truth.json").read_bytes()}
    lens = tmp_path / "lens"
    write_capture(through_the_lens(read_capture(pinhole), LENS), lens, True, extra=truth)
    undeclared = tmp_path / "undeclared"
    raw = through_the_lens(read_capture(pinhole), LENS)
    raw.distortion = None  # a folder that forgot its lens
    write_capture(raw, undeclared, True, extra=truth)
    results = [
        calibrated(capture, tmp_path / f"{capture.name}.txt")
        for capture in (pinhole, lens, undeclared)
    ]
    assert results[0]["wrong_ids"] == results[1]["wrong_ids"] == 0
    plain, undistorted, ignored = per_module_mean(results)
    assert undistorted <= plain + 0.05
    assert ignored > undistorted + 0.03  # the lens matters, and undoing it is what helps


def test_a_depth_two_percent_long_is_measured_from_the_poses_and_corrected(tmp_path):
    """Known poses place the views; depth 2 % too long moves each view along its own rays, so
    they meet only once the depth is divided by 1.02 (without it: 18 phantom modules)."""
    from skincal.synth.camera_errors import CameraErrors, with_camera_errors

    exact = tmp_path / "exact"
    render = RenderSettings(views=2, resolution=(848, 480), seed=35, style="lab")
    synth_capture(SynthCaptureRequest(exact, "demo", render=render, write_poses=True))
    truth = {"truth.json": (exact / "truth.json").read_bytes()}
    long = tmp_path / "long"
    erred = with_camera_errors(read_capture(exact), CameraErrors(depth_scale_error=0.02))
    write_capture(erred, long, True, extra=truth)
    plain = calibrated(exact, tmp_path / "exact.txt")
    runner = CliRunner()
    args = ["calibrate", long, "--ini", demo_layout_path(), "--link", "demo_link", "--no-adapt"]
    args += ["--out", tmp_path / "long.txt", "--report", tmp_path / "report"]
    done = runner.invoke(app, [str(a) for a in args])
    assert done.exit_code == 0, done.output
    findings = json.loads((tmp_path / "report" / "summary.json").read_text())["findings"]
    line = next(f for f in findings if f.startswith("depth scale from the known poses"))
    factor = float(line.split("depth times ")[1].split(";")[0])
    assert abs(factor * 1.02 - 1.0) < 0.003
    compared = runner.invoke(
        app, ["compare", str(tmp_path / "long.txt"), str(long / "truth.json"), "--json"]
    )
    corrected = json.loads(compared.stdout)
    assert corrected["wrong_ids"] == 0 and corrected["compared"] >= plain["compared"] - 2
    assert corrected["absolute"]["mean_mm"] <= plain["absolute"]["mean_mm"] + 0.15
    assert corrected["shape"]["mean_mm"] <= plain["shape"]["mean_mm"] + 0.15
