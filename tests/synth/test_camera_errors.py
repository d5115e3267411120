"""The twin's camera errors change the capture folder as a faulty camera would, and nothing
else."""

import numpy as np
import pytest
from typer.testing import CliRunner

from skincal.capture import CameraIntrinsics, Capture, Frame
from skincal.cli.app import app
from skincal.errors import SkincalError
from skincal.synth.camera_errors import CameraErrors, with_camera_errors


def exact_capture():
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 0.5, (48, 64)).astype(np.float32)
    color = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
    return Capture(CameraIntrinsics.from_fov(64, 48, 69.0), [Frame(color, depth, "000000")])


def test_each_error_does_what_it_says():
    exact = exact_capture()
    frame = exact.frames[0]
    longer = with_camera_errors(exact, CameraErrors(depth_scale_error=0.01))
    assert np.allclose(longer.frames[0].depth, frame.depth * 1.01)
    assert np.array_equal(longer.frames[0].color, frame.color)
    shifted = with_camera_errors(exact, CameraErrors(depth_shift_px=(2.0, 1.0))).frames[0].depth
    assert np.array_equal(shifted[1:, 2:], frame.depth[:-1, :-2]) and not shifted[0].any()
    wider = with_camera_errors(exact, CameraErrors(focal_error=0.01)).intrinsics
    assert wider.fx == pytest.approx(exact.intrinsics.fx * 1.01) and wider.cx == exact.intrinsics.cx
    lens = (-0.1, 0.02, 0.0, 0.0, 0.0)
    through = with_camera_errors(exact, CameraErrors(lens=lens))
    assert through.distortion.model == "brown_conrady" and through.distortion.coeffs == lens
    assert with_camera_errors(exact, CameraErrors(lens=lens, declare_lens=False)).distortion is None
    warped = with_camera_errors(exact, CameraErrors(depth_warp_mm=1.0)).frames[0].depth
    change = (warped - frame.depth) * 1e3
    assert abs(np.abs(change).max() - 1.0) < 1e-3 and np.abs(np.diff(change, axis=1)).max() < 0.2


def test_out_of_range_errors_are_named():
    with pytest.raises(SkincalError, match="--depth-scale-error"):
        CameraErrors(depth_scale_error=0.5)
    with pytest.raises(SkincalError, match="--lens"):
        CameraErrors(lens=(2.0, 0, 0, 0, 0))
    result = CliRunner().invoke(app, ["synth", "capture", "--lens=0.1,0.2", "--out", "x"])
    assert result.exit_code == 2 and "--lens" in result.stderr
