"""The twin's markers are drawn where their truth says, and the detector finds them there."""

import numpy as np

from skincal.anchor.markers import detect_markers
from skincal.synth.parts import load_part
from skincal.synth.twin import RenderSettings, render_capture


def test_detected_marker_centres_are_the_projected_truth():
    capture, truth, _ = render_capture(
        load_part("demo"), RenderSettings(3, (1280, 720), seed=6, markers=4)
    )
    centres = {m["id"]: np.array(m["p_link"]) for m in truth["markers"]}
    found = 0
    for frame in capture.frames:
        ids, uv, corners = detect_markers(frame.color)
        assert corners.shape == (len(ids), 4, 2)
        T_cam_link = np.linalg.inv(frame.T_link_cam)
        for marker, centre_uv in zip(ids, uv, strict=True):
            p = T_cam_link[:3, :3] @ centres[int(marker)] + T_cam_link[:3, 3]
            assert np.linalg.norm(capture.intrinsics.project(p[None])[0] - centre_uv) < 1.5
            found += 1
    assert found >= 4


def test_no_markers_is_empty_with_the_right_shapes():
    ids, uv, corners = detect_markers(np.zeros((48, 64, 3), np.uint8))
    assert ids.shape == (0,) and uv.shape == (0, 2) and corners.shape == (0, 4, 2)
