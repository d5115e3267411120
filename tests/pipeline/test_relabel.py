"""Relabelling a capture from a calibration: the twin's truth projected gives the pixels the
twin shows; a calibration's views sidecar holds its cameras; the network fine-tuned on a
calibration (``train --from-calibration``) finds the capture's taxels; the usual mistakes."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from skincal.capture.folder import read_capture
from skincal.cli.app import app
from skincal.detect.detector import Detections, TaxelDetector
from skincal.evaluate.detection import evaluate_frame
from skincal.model.demo import demo_layout_path
from skincal.pipeline.relabel import calibration_labels, missed_share, views_path
from skincal.pipeline.synth_jobs import RenderSettings, SynthCaptureRequest, synth_capture

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def calibrate_demo(capture, *args):
    """``skincal calibrate CAPTURE --ini <demo layout> --link demo_link ARGS...``."""
    return run("calibrate", capture, "--ini", demo_layout_path(), "--link", "demo_link", *args)


@pytest.fixture(scope="module")
def capture_and_result(tmp_path_factory):
    """A twin capture of the demo part and its calibration (known poses anchor)."""
    folder = tmp_path_factory.mktemp("relabel")
    capture = folder / "capture"
    render = RenderSettings(views=2, resolution=(848, 480), seed=33, style="lab")
    synth_capture(SynthCaptureRequest(capture, "demo", render=render, write_poses=True))
    result = folder / "demo.txt"
    done = calibrate_demo(capture, "--out", result)
    assert done.exit_code == 0, done.output
    return capture, result


def test_the_truth_projected_is_what_the_twin_shows(capture_and_result):
    capture_path, _ = capture_and_result
    capture = read_capture(capture_path)
    truth = json.loads((capture_path / "truth.json").read_text())
    points = np.array([t["p_link"] for t in truth["taxels"]])
    normals = np.array([t["n_link"] for t in truth["taxels"]])
    poses = [np.array(f["T_link_cam"]) for f in truth["frames"]]
    labels = calibration_labels(points, normals, poses, capture)
    for uv, seen in zip(labels, truth["frames"], strict=True):
        good_found, good, any_found, n, errors = evaluate_frame(uv, seen)
        assert good_found / good >= 0.97 and any_found / n >= 0.97, (good_found, good, n)
        assert np.median(errors) < 0.05


def test_missed_share_counts_labels_without_a_detection():
    grid = np.array([[u, v] for u in range(0, 100, 10) for v in range(0, 100, 10)], float)
    found = Detections(grid[:80] + 1.0, np.ones(80), np.full(80, "taxel"))
    assert missed_share([grid], [found]) == pytest.approx(0.2)
    assert missed_share([grid], [Detections.empty()]) == 1.0
    assert missed_share([np.zeros((0, 2))], [found]) == 0.0


def test_views_sidecar_holds_the_cameras_and_trains_a_detector(capture_and_result, tmp_path):
    capture_path, result = capture_and_result
    truth = json.loads((capture_path / "truth.json").read_text())
    views = json.loads(views_path(result).read_text())
    assert views["frames"] == ["000000", "000001"]
    for T, seen in zip(views["T_link_cam"], truth["frames"], strict=True):
        T, T_true = np.array(T), np.array(seen["T_link_cam"])
        assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 3e-3
        turn = np.arccos(np.clip((np.trace(T[:3, :3].T @ T_true[:3, :3]) - 1) / 2, -1, 1))
        assert np.degrees(turn) < 0.5
    weights = tmp_path / "own.pt"
    done = run("train", capture_path, "--from-calibration", result, "--out", weights)
    assert done.exit_code == 0, done.output
    detector = TaxelDetector.load(weights)
    # no colour is assumed: the look is learnt from the capture
    assert detector.gate.low == (0, 0, 0) and detector.gate.high == (255, 255, 255)
    capture = read_capture(capture_path)
    totals = np.zeros(4)
    for frame, seen in zip(capture.frames, truth["frames"], strict=True):
        found = detector.detect(frame.color, frame.depth, capture.intrinsics.fx).of_kind("taxel")
        totals += evaluate_frame(found.uv, seen)[:4]
    assert totals[0] / totals[1] >= 0.9 and totals[2] / totals[3] >= 0.9, totals


def test_relabelling_mistakes_name_the_file_and_field(capture_and_result, tmp_path):
    capture_path, result = capture_and_result
    alone = run("train", "--from-calibration", result, "--out", tmp_path / "w.pt")
    assert alone.exit_code == 2 and "go together" in alone.output
    moved = tmp_path / "moved.txt"
    moved.write_text(result.read_text())
    missing = run("train", capture_path, "--from-calibration", moved, "--out", tmp_path / "w.pt")
    assert missing.exit_code == 2 and "moved.views.json" in missing.output
    views = json.loads(views_path(result).read_text())
    views["T_link_cam"][1] = [[1, 0, 0]]
    views_path(moved).write_text(json.dumps(views))
    bad = run("train", capture_path, "--from-calibration", moved, "--out", tmp_path / "w.pt")
    assert bad.exit_code == 2 and "T_link_cam" in bad.output and "000001" in bad.output
    views["frames"][1] = "000009"
    views_path(moved).write_text(json.dumps(views))
    other = run("train", capture_path, "--from-calibration", moved, "--out", tmp_path / "w.pt")
    assert other.exit_code == 2 and "not in the views file" in other.output
    assert not (tmp_path / "w.pt").exists()


def test_adapt_runs_the_second_pass_and_keeps_a_right_calibration(capture_and_result, tmp_path):
    capture_path, _ = capture_and_result
    out = tmp_path / "again.txt"
    done = calibrate_demo(capture_path, "--adapt", "--out", out)
    assert done.exit_code == 0, done.output
    assert "relabelled pass (" in done.output
    truth = capture_path / "truth.json"
    summary = json.loads(run("compare", out, truth, "--ids-from", truth, "--json").stdout)
    assert summary["coverage"] >= 0.95 and summary["wrong_ids"] == 0, summary
    assert summary["absolute"]["mean_mm"] < 1.0
    # --no-adapt never relabels
    once = calibrate_demo(capture_path, "--no-adapt", "--out", tmp_path / "once.txt")
    assert once.exit_code == 0 and "relabelled" not in once.output
