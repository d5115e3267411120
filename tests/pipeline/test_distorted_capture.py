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
from skincal.pipeline.synth_jobs import synth_capture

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


def test_a_distorted_capture_with_its_lens_calibrates_like_the_pinhole_one(tmp_path):
    pinhole = tmp_path / "pinhole"
    synth_capture(
        pinhole, "demo", views=2, resolution=(848, 480), seed=33, style="lab", write_poses=True
    )
    truth = {"truth.json": (pinhole / "truth.json").read_bytes()}
    lens = tmp_path / "lens"
    write_capture(through_the_lens(read_capture(pinhole), LENS), lens, True, extra=truth)
    plain = calibrated(pinhole, tmp_path / "pinhole.txt")
    undistorted = calibrated(lens, tmp_path / "lens.txt")
    assert undistorted["wrong_ids"] == 0
    assert undistorted["compared"] >= plain["compared"] - 1
    assert undistorted["absolute"]["mean_mm"] <= plain["absolute"]["mean_mm"] + 0.03
    assert undistorted["shape"]["mean_mm"] <= plain["shape"]["mean_mm"] + 0.03
