import json

import numpy as np
import pytest

from shared_inputs import small_capture
from skincal.capture import read_capture, write_capture
from skincal.errors import CaptureError


def test_round_trip(tmp_path):
    capture = small_capture()
    write_capture(capture, tmp_path / "c", write_poses=True)
    back = read_capture(tmp_path / "c")
    assert back.intrinsics == capture.intrinsics
    for a, b in zip(capture.frames, back.frames, strict=True):
        assert np.array_equal(a.color, b.color)
        assert np.abs(a.depth - b.depth).max() <= 0.5e-3 + 1e-6  # 1 mm steps
        assert np.array_equal(b.T_link_cam, np.eye(4))
    data = json.loads((tmp_path / "c" / "intrinsic.json").read_text())
    assert data["intrinsic_matrix"][6] == pytest.approx(capture.intrinsics.cx)  # column-major


def test_capture_without_depth_or_with_wrong_sizes(tmp_path):
    write_capture(small_capture(), tmp_path / "c")
    for p in (tmp_path / "c" / "depth").iterdir():
        p.unlink()
    with pytest.raises(CaptureError, match="no depth images"):
        read_capture(tmp_path / "c")
    write_capture(small_capture(), tmp_path / "d")
    data = json.loads((tmp_path / "d" / "intrinsic.json").read_text())
    data["width"] = 80
    (tmp_path / "d" / "intrinsic.json").write_text(json.dumps(data))
    with pytest.raises(CaptureError, match="intrinsic.json says 80x48"):
        read_capture(tmp_path / "d")
    with pytest.raises(CaptureError, match="not found"):
        read_capture(tmp_path / "absent")


def test_failed_write_leaves_nothing(tmp_path):
    capture = small_capture()
    capture.frames[1].color = None  # breaks half-way
    with pytest.raises(TypeError):
        write_capture(capture, tmp_path / "c")
    assert list(tmp_path.iterdir()) == []
