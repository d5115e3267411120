"""Broken captures through the commands: exit 2, one line naming the file and field, and
nothing written."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from shared_inputs import calibrate_demo_args, small_capture
from skincal.capture import write_capture
from skincal.cli.app import app

runner = CliRunner()


def good_capture(folder, poses=True):
    write_capture(small_capture(2), folder, poses)
    return folder


def edit_json(path, change):
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def matrix_set(index, value):
    def change(data):
        data["intrinsic_matrix"][index] = value

    return change


def pose_set(value):
    def change(data):
        data["T_link_cam"][1] = value

    return change


def rename_depth(capture):
    (capture / "depth" / "000001.png").rename(capture / "depth" / "000007.png")


def scaled_pose():
    T = (np.eye(4) * 2.0).tolist()
    T[3][3] = 1.0
    return T


# name: (how the capture is broken, file named in the message, field or text in it)
BROKEN = {
    "depth names differ": (rename_depth, "color/000001.png", "no depth image of the same name"),
    "zero focal length": (
        lambda c: edit_json(c / "intrinsic.json", matrix_set(0, 0.0)),
        "intrinsic.json",
        "field 'intrinsic_matrix': focal lengths must be > 0",
    ),
    "NaN focal length": (
        lambda c: edit_json(c / "intrinsic.json", matrix_set(4, float("nan"))),
        "intrinsic.json",
        "field 'intrinsic_matrix': expected a finite number, got nan",
    ),
    "principal point outside": (
        lambda c: edit_json(c / "intrinsic.json", matrix_set(6, 900.0)),
        "intrinsic.json",
        "principal point (900, 23.5) is outside",
    ),
    "width as text": (
        lambda c: edit_json(c / "intrinsic.json", lambda d: d.update(width="640px")),
        "intrinsic.json",
        "field 'width'",
    ),
    "intrinsics just a number": (
        lambda c: (c / "intrinsic.json").write_text("5"),
        "intrinsic.json",
        "expected an object",
    ),
    "intrinsics in UTF-16": (
        lambda c: (c / "intrinsic.json").write_bytes(
            (c / "intrinsic.json").read_text().encode("utf-16")
        ),
        "intrinsic.json",
        "UTF-16",
    ),
    "implausible depth scale": (
        lambda c: edit_json(c / "intrinsic.json", lambda d: d.update(depth_scale=1.0)),
        "depth/000000.png",
        "field 'depth_scale'",
    ),
    "3x4 pose": (
        lambda c: edit_json(c / "poses.json", pose_set(np.eye(4)[:3].tolist())),
        "poses.json",
        "field 'T_link_cam[1]'",
    ),
    "non-finite pose": (
        lambda c: edit_json(c / "poses.json", pose_set([[1e400] * 4] * 4)),
        "poses.json",
        "field 'T_link_cam[1]'",
    ),
    "pose not rigid": (
        lambda c: edit_json(c / "poses.json", pose_set(scaled_pose())),
        "poses.json",
        "not a rigid transform",
    ),
    "poses a number": (
        lambda c: (c / "poses.json").write_text('{"T_link_cam": 5}'),
        "poses.json",
        "not a list for 2 frames",
    ),
}


def one_line_error(result, name: str, what: str) -> None:
    assert result.exit_code == 2, result.output
    message = result.stderr.strip()
    assert "Traceback" not in result.output
    assert len(message.splitlines()) <= 2, message  # one message (rich may wrap a long line)
    flat = " ".join(message.split())
    assert name in flat and what in flat, message


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_a_broken_capture_is_refused_and_nothing_is_written(tmp_path, case):
    breaks, name, what = BROKEN[case]
    capture = good_capture(tmp_path / "capture")
    breaks(capture)
    detected = runner.invoke(
        app, ["detect", str(capture), "--method", "geometry", "--out", str(tmp_path / "det")]
    )
    one_line_error(detected, name, what)
    calibrated = runner.invoke(
        app, calibrate_demo_args(capture, tmp_path / "out" / "demo.txt", tmp_path / "report")
    )
    one_line_error(calibrated, name, what)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["capture"]


def test_a_bad_later_input_of_detect_leaves_no_frames_behind(tmp_path):
    good = good_capture(tmp_path / "good")
    bad = good_capture(tmp_path / "bad")
    rename_depth(bad)
    out = tmp_path / "det"
    result = runner.invoke(
        app, ["detect", str(good), str(bad), "--method", "geometry", "--out", str(out)]
    )
    one_line_error(result, "000001.png", "no depth image")
    assert not out.exists()
