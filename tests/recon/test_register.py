"""View registration against the twin's known camera poses."""

import numpy as np
import pytest

from skincal.detect.detector import TaxelDetector
from skincal.recon.lift import lift_detections
from skincal.recon.register import register_views, view_clouds
from skincal.synth.parts import load_part
from skincal.synth.twin import RenderSettings, render_capture


@pytest.fixture(scope="module")
def demo_views():
    capture, truth, _ = render_capture(
        load_part("demo"), RenderSettings(3, (848, 480), seed=5, style="lab")
    )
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


def _worst_errors_at_skin(capture, lifted, results, reference=1):
    """{view: metres} the farthest any of the view's taxels lies from where the true
    relative pose puts it (each registration asserted to have succeeded)."""
    T_link_ref = capture.frames[reference].T_link_cam
    worst = {}
    for result in results:
        assert result, result.reason
        truth = np.linalg.inv(T_link_ref) @ capture.frames[result.view].T_link_cam
        p = lifted[result.view].points
        mine = p @ result.T_ref_cam[:3, :3].T + result.T_ref_cam[:3, 3]
        true = p @ truth[:3, :3].T + truth[:3, 3]
        worst[result.view] = float(np.linalg.norm(mine - true, axis=1).max())
    return worst


def test_views_register_to_their_true_relative_poses(demo_views):
    capture, lifted, clouds = demo_views
    worst = _worst_errors_at_skin(capture, lifted, register_views(clouds, reference=1))
    assert max(worst.values()) < 1.0e-3, worst


def test_views_with_their_colours_register_to_their_true_relative_poses(demo_views):
    # each view's colours are lit by a ring light on its camera; with the depth refitted on
    # colour after the taxels had pinned the slide along the cylinder, one view lay 51-87 mm
    # off
    capture, lifted, _ = demo_views
    clouds = [
        view_clouds(f.depth, capture.intrinsics, t, f.color)
        for f, t in zip(capture.frames, lifted, strict=True)
    ]
    worst = _worst_errors_at_skin(capture, lifted, register_views(clouds, reference=1))
    assert max(worst.values()) < 1.0e-3, worst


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


def _lattice_taxels(points, frame="cam0"):
    from skincal.recon.lift import LiftedTaxels

    n = len(points)
    return LiftedTaxels(
        frame,
        points,
        np.tile([0.0, 0.0, -1.0], (n, 1)),
        np.zeros((n, 2)),
        np.full(n, "taxel", dtype="<U7"),
        np.ones(n),
        np.full(n, 1e-3),
        np.zeros(n, int),
        np.full(n, 50),
    )


def test_a_tight_pose_outscores_a_loose_one_that_pairs_more_pads():
    from skincal.recon.register import _pairing_score

    # a triangular lattice of pads 6.5 mm apart at 0.4 m: the right pose lays every pad of
    # a 60-pad view within 0.7 mm (noise), a wrong one lays 80 pads 1.5-2 mm off
    rng = np.random.default_rng(5)
    i, j = np.meshgrid(np.arange(12), np.arange(10))
    grid = np.c_[(i + 0.5 * (j % 2)).ravel() * 6.5e-3, j.ravel() * 5.63e-3, np.full(i.size, 0.4)]
    target = _lattice_taxels(grid)
    right = _lattice_taxels(grid[:60] + rng.normal(0, 0.4e-3, (60, 3)))
    loose = grid[:80] + np.c_[rng.uniform(1.5e-3, 2e-3, 80), np.zeros((80, 2))]
    wrong = _lattice_taxels(loose)
    assert _pairing_score(right, target, np.eye(4)) > 1.5 * _pairing_score(wrong, target, np.eye(4))
