"""View registration against the twin's known camera poses."""

import numpy as np
import pytest

from skincal.detect.detector import TaxelDetector
from skincal.recon.lift import lift_detections
from skincal.recon.register import register_views, view_clouds
from skincal.synth.parts import load_part
from skincal.synth.twin import render_capture


@pytest.fixture(scope="module")
def demo_views():
    capture, truth, _ = render_capture(load_part("demo"), 3, (848, 480), seed=5, style="lab")
    detector = TaxelDetector.load()
    lifted = []
    for index, frame in enumerate(capture.frames):
        found = detector.detect(frame.color, frame.depth, capture.intrinsics.fx)
        lifted.append(
            lift_detections(
                found.uv, frame.depth, capture.intrinsics, found.kind, found.score, index
            )
        )
    clouds = [
        view_clouds(f.depth, capture.intrinsics, t)
        for f, t in zip(capture.frames, lifted, strict=True)
    ]
    return capture, lifted, clouds


def test_views_register_to_their_true_relative_poses(demo_views):
    capture, lifted, clouds = demo_views
    results = register_views(clouds, reference=1)
    T_link_ref = capture.frames[1].T_link_cam
    for result in results:
        assert result, result.reason
        truth = np.linalg.inv(T_link_ref) @ capture.frames[result.view].T_link_cam
        # error at the skin: the view's taxels mapped both ways
        p = lifted[result.view].points
        mine = p @ result.T_ref_cam[:3, :3].T + result.T_ref_cam[:3, 3]
        true = p @ truth[:3, :3].T + truth[:3, 3]
        assert np.linalg.norm(mine - true, axis=1).max() < 1.0e-3, result.view


def test_a_view_of_something_else_is_left_out_with_a_reason(demo_views):
    capture, lifted, clouds = demo_views
    # a flat wall with a few taxels on it: nothing in common with the part
    flat = np.full_like(capture.frames[0].depth, 0.6)
    stranger = view_clouds(
        flat, capture.intrinsics, lifted[0].select(np.arange(len(lifted[0])) < 5)
    )
    results = register_views([clouds[1], stranger], reference=0)
    assert results[0] and not results[1]
    assert results[1].reason
