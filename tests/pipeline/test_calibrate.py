"""Calibrate end to end on twin captures, checked against the twin's truth, and the messages
for the usual mistakes."""

import csv
import json
import shutil

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from shared_inputs import lab_demo_capture
from skincal.cli.app import app
from skincal.model.demo import demo_layout_path
from skincal.model.positions import read_positions
from skincal.pipeline.synth_jobs import (
    RenderSettings,
    SynthCaptureRequest,
    Variant,
    synth_capture,
)

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def calibrate(capture, ini, link, *args):
    """``skincal calibrate CAPTURE --ini INI --link LINK ARGS...``."""
    return run("calibrate", capture, "--ini", ini, "--link", link, *args)


def calibrate_demo(capture, *args):
    """``skincal calibrate CAPTURE --ini <demo layout> --link demo_link ARGS...``."""
    return calibrate(capture, demo_layout_path(), "demo_link", *args)


def calibrate_right_lower_leg(capture, icub_data, *args):
    """``skincal calibrate CAPTURE`` of the right lower leg with ``--prior urdf``, ARGS..."""
    ini = icub_data / "skinGui" / "right_leg_lower.ini"
    return calibrate(capture, ini, "r_lower_leg", "--prior", "urdf", *args)


def compared_with_truth(result, capture, seen_only=True):
    """``skincal compare --json`` of a result against a twin capture's truth, as a dict."""
    args = ["compare", result, capture / "truth.json", "--json"]
    if seen_only:
        args += ["--ids-from", capture / "truth.json"]
    compared = run(*args)
    assert compared.exit_code == 0, compared.output
    return json.loads(compared.stdout)


def truth_of(folder):
    truth = json.loads((folder / "truth.json").read_text())
    ids = np.array([t["id"] for t in truth["taxels"]])
    points = np.array([t["p_link"] for t in truth["taxels"]])
    return truth, ids, points


def errors_against_truth(positions, folder) -> np.ndarray:
    """(K,) metres: each calibrated row's distance from the twin's truth of the same id."""
    _, ids, points = truth_of(folder)
    row = {int(i): k for k, i in enumerate(ids)}
    used = [i for i in np.flatnonzero(positions.used_rows) if i in row]
    return np.linalg.norm(positions.positions[used] - points[[row[i] for i in used]], axis=1)


@pytest.fixture(scope="module")
def demo_capture(tmp_path_factory):
    return lab_demo_capture(tmp_path_factory.mktemp("demo") / "capture", seed=21)


def test_demo_part_calibrated_with_known_poses_matches_the_truth(demo_capture, tmp_path):
    out = tmp_path / "demo.txt"
    report = tmp_path / "report"
    result = calibrate_demo(demo_capture, "--out", out, "--report", report)
    assert result.exit_code == 0, result.output
    assert "known poses" in result.output
    positions = read_positions(out)
    assert positions.name == "demo_link"
    used = np.flatnonzero(positions.used_rows)
    # real unit normals on every calibrated row
    assert np.allclose(np.linalg.norm(positions.normals[used], axis=1), 1.0, atol=1e-5)
    error = errors_against_truth(positions, demo_capture)
    assert np.mean(error) < 1.0e-3 and np.max(error) < 3.0e-3
    # the sidecar holds the positions file's taxels, row for row (they are published together)
    sidecar = list(csv.DictReader(out.with_name("demo.taxels.csv").open()))
    ids = np.array([int(r["taxel_id"]) for r in sidecar])
    xyz = np.array([[float(r[k]) for k in "xyz"] for r in sidecar])
    assert set(ids) == set(used) and np.allclose(xyz, positions.positions[ids], atol=2e-6)
    # the report tells the same calibration: counts, modules, every taxel in the 3D view
    summary = json.loads((report / "summary.json").read_text())
    assert summary["taxels"] == len(sidecar) and summary["link"] == "demo_link"
    modules = list(csv.DictReader((report / "modules.csv").open()))
    assert len(modules) == summary["modules_identified"]
    assert {int(r["module"]) for r in modules} == {int(r["module_id"]) for r in sidecar}
    page = (report / "taxels_3d.html").read_text()
    assert all(f"taxel {t} (module {t // 12})" in page for t in ids)
    for name in ("taxels_3d.png", "views/000000.png"):
        image = cv2.imread(str(report / name))
        assert image is not None and min(image.shape[:2]) >= 200, name
    # compare against the truth, from the command line, with a threshold
    compared = run(
        "compare",
        out,
        demo_capture / "truth.json",
        "--ids-from",
        demo_capture / "truth.json",
        "--json",
        "--max-mean-mm",
        "1.0",
    )
    assert compared.exit_code == 0, compared.output
    summary = json.loads(compared.stdout)
    assert summary["coverage"] >= 0.95 and summary["wrong_ids"] == 0
    strict = run("compare", out, demo_capture / "truth.json", "--max-mean-mm", "0.01")
    assert strict.exit_code == 1


def test_without_poses_the_views_are_registered_from_the_images(demo_capture, tmp_path):
    capture = tmp_path / "capture"
    shutil.copytree(demo_capture, capture)
    (capture / "poses.json").unlink()
    out = tmp_path / "demo.txt"
    # anchored through a prior: the demo model file (from its exact module frames)
    prior = tmp_path / "prior.txt"
    from skincal.model.builders import model_from_module_frames
    from skincal.model.demo import DEMO_FRAME, demo_layout, demo_module_frames
    from skincal.pipeline.model_jobs import export_model

    layout = demo_layout()
    export_model(
        model_from_module_frames(layout, demo_module_frames(layout), DEMO_FRAME), layout, prior
    )
    result = calibrate_demo(capture, "--prior", prior, "--out", out)
    assert result.exit_code == 0, result.output
    assert "anchor: prior" in result.output
    error = errors_against_truth(read_positions(out), capture)
    # the prior's flat modules stand up to 1.3 mm off the 45 mm cylinder at their corners, and
    # no link mesh corrects the height here: the anchor inherits part of that
    assert np.mean(error) < 1.5e-3
    summary = compared_with_truth(out, capture, seen_only=False)
    assert summary["shape"]["mean_mm"] < 0.5 and summary["wrong_ids"] == 0


def test_right_lower_leg_with_the_urdf_prior_and_its_swapped_modules(icub_data, tmp_path):
    capture = tmp_path / "capture"
    variant = Variant(remount_mm=1.0, remount_deg=1.0)
    render = RenderSettings(views=2, resolution=(848, 480), seed=31, variant=variant)
    synth_capture(SynthCaptureRequest(capture, "right_leg_lower", render=render))
    out = tmp_path / "rll.txt"
    result = calibrate_right_lower_leg(capture, icub_data, "--out", out)
    assert result.exit_code == 0, result.output
    # the URDF frames of modules 43 and 46 are swapped against this robot's wiring
    assert "module 43: the prior has module 46 here" in result.output
    summary = compared_with_truth(out, capture)
    assert summary["wrong_ids"] == 0 and summary["coverage"] >= 0.95
    assert summary["absolute"]["mean_mm"] < 1.0


def test_usual_mistakes_get_one_line_and_exit_2(demo_capture, icub_data, tmp_path):
    out = tmp_path / "x.txt"
    ini = demo_layout_path()
    # capture without depth
    no_depth = tmp_path / "no_depth"
    shutil.copytree(demo_capture, no_depth)
    shutil.rmtree(no_depth / "depth")
    result = calibrate_demo(no_depth, "--out", out)
    assert result.exit_code == 2 and "depth" in result.output
    # a link the robot does not have
    result = calibrate(demo_capture, ini, "r_lower_legg", "--robot", "iCubGazeboV2_7", "--out", out)
    assert result.exit_code == 2 and "--link" in result.output and "r_lower_leg" in result.output
    # the .ini of another part
    result = calibrate(demo_capture, icub_data / "skinGui" / "torso.ini", "demo_link", "--out", out)
    assert result.exit_code == 2 and "is it the .ini of this part" in result.output
    # not a .txt
    result = calibrate_demo(demo_capture, "--out", tmp_path / "x.csv")
    assert result.exit_code == 2 and ".txt" in result.output
    # a prior in another link's frame
    result = calibrate_demo(
        demo_capture, "--prior", icub_data / "positions" / "right_leg_lower.txt", "--out", out
    )
    assert result.exit_code == 2 and "frame" in result.output
    assert not out.exists()
    # a compare reference in another frame
    result = run(
        "compare",
        icub_data / "positions" / "right_leg_lower.txt",
        icub_data / "positions" / "left_leg_lower.txt",
    )
    assert result.exit_code == 2 and "frame" in result.output


def test_markers_anchor_puts_the_skin_in_the_link_frame(tmp_path):
    capture = tmp_path / "capture"
    render = RenderSettings(views=3, seed=6, style="default", markers=4)
    truth = synth_capture(SynthCaptureRequest(capture, "demo", render=render))
    assert len(truth["markers"]) >= 3 and (capture / "markers.csv").exists()
    out = tmp_path / "demo.txt"
    result = calibrate_demo(capture, "--markers", capture / "markers.csv", "--out", out)
    assert result.exit_code == 0, result.output
    assert "anchor: markers" in result.output
    summary = compared_with_truth(out, capture)
    assert summary["absolute"]["mean_mm"] < 1.0 and summary["wrong_ids"] == 0


def test_markers_file_mistakes(tmp_path):
    from skincal.anchor.markers import anchor_by_markers, read_markers
    from skincal.errors import SkincalError

    bad = tmp_path / "m.csv"
    bad.write_text("id,x,y,z\n0,0,0,0\n")
    with pytest.raises(SkincalError, match="header marker_id,x,y,z"):
        read_markers(bad)
    bad.write_text("marker_id,x,y,z\n0,0,0,0\n1,10,0,0\n2,0,1,0\n")
    with pytest.raises(SkincalError, match="metres") as err:
        read_markers(bad)
    assert err.value.line == 3
    bad.write_text("marker_id,x,y,z\n0,0,0,0\n1,0.1,0,0\n")
    with pytest.raises(SkincalError, match="at least 3"):
        read_markers(bad)
    known = {0: np.zeros(3), 1: np.array([0.1, 0, 0]), 2: np.array([0, 0.1, 0])}
    result = anchor_by_markers({0: [np.zeros(3)], 7: [np.ones(3)]}, known)
    assert not result and "show more markers" in result.reason and "[7]" in result.reason


def test_picked_origin_module_is_the_output_frame(demo_capture, tmp_path):
    out = tmp_path / "demo.txt"
    capture = tmp_path / "capture"
    shutil.copytree(demo_capture, capture)
    (capture / "poses.json").unlink()
    result = calibrate_demo(capture, "--origin-module", 4, "--out", out)
    assert result.exit_code == 0, result.output
    assert "picked origin (module 4)" in result.output and "not in the link's" in result.output
    positions = read_positions(out)
    # module 4's frame: its centre pad at the origin, its pads in the z = 0 plane. The module
    # is draped on a curved part, so the centre pad stands off its pads' plane by the sag the
    # truth shows
    centre = positions.positions[4 * 12 + 3]
    _, truth_ids, truth_points = truth_of(capture)
    module = truth_points[(truth_ids >= 4 * 12) & (truth_ids < 5 * 12)]
    normal = np.linalg.svd(module - module.mean(axis=0))[2][2]
    truth_centre = truth_points[truth_ids == 4 * 12 + 3][0]
    sag = abs((truth_centre - module.mean(axis=0)) @ normal)
    assert np.linalg.norm(centre[:2]) < 0.5e-3
    assert abs(abs(centre[2]) - sag) < 0.3e-3
    pads = positions.positions[4 * 12 : 4 * 12 + 12][positions.used_rows[4 * 12 : 4 * 12 + 12]]
    assert np.abs(pads[:, 2]).max() < 1.5e-3
    # and the shape matches the truth
    assert compared_with_truth(out, capture, seen_only=False)["shape"]["mean_mm"] < 0.6
    missing = calibrate_demo(capture, "--origin-module", 99, "--out", out)
    assert missing.exit_code == 2 and "module 99 was not identified" in missing.output


def test_rerun_recording_of_a_calibration(demo_capture, tmp_path):
    pytest.importorskip("rerun")
    out, rrd = tmp_path / "demo.txt", tmp_path / "run.rrd"
    result = calibrate_demo(demo_capture, "--out", out, "--rerun", rrd)
    assert result.exit_code == 0, result.output
    data = rrd.read_bytes()
    assert data[:4] == b"RRF2" and len(data) > 100_000  # images, depth, taxels
    assert b"link/taxels" in data and b"link/camera_0/color" in data
    bad = calibrate_demo(demo_capture, "--out", out, "--rerun", tmp_path / "run.txt")
    assert bad.exit_code == 2 and ".rrd" in bad.output


def test_a_look_the_network_never_saw_calibrated_by_geometry(tmp_path):
    """Copper discs on green soldermask (the palm's look): the shipped network finds too few
    pads to calibrate; ``--method geometry`` calibrates it against the truth."""
    capture = lab_demo_capture(tmp_path / "copper", seed=23, skin_look="copper")
    network = calibrate_demo(capture, "--out", tmp_path / "network.txt")
    out = tmp_path / "geometry.txt"
    result = calibrate_demo(capture, "--method", "geometry", "--out", out)
    assert result.exit_code == 0, result.output
    summary = compared_with_truth(out, capture)
    assert summary["coverage"] >= 0.98 and summary["wrong_ids"] == 0, summary
    assert summary["absolute"]["mean_mm"] < 1.0
    if network.exit_code == 0:
        assert compared_with_truth(tmp_path / "network.txt", capture)["coverage"] < 0.5


def test_unknown_detector_method_is_a_user_error(demo_capture, tmp_path):
    result = calibrate_demo(demo_capture, "--method", "magic", "--out", tmp_path / "x.txt")
    assert result.exit_code == 2 and "--method" in result.output
    assert not (tmp_path / "x.txt").exists()


def _truth_detections(capture, folder, noise_px=0.3, seed=0):
    """The twin's visible taxels as the user's detections, one CSV per frame, with noise."""
    truth = json.loads((capture / "truth.json").read_text())
    rng = np.random.default_rng(seed)
    folder.mkdir()
    for index, frame in enumerate(truth["frames"]):
        rows = ["u,v,score,kind"]
        for t in frame["visible"]:
            u, v = np.array([t["u"], t["v"]]) + rng.normal(0, noise_px, 2)
            rows.append(f"{u:.2f},{v:.2f},1.0,taxel")
        (folder / f"{index:06d}.csv").write_text("\n".join(rows) + "\n")
    return folder


def test_your_own_detections_calibrate_to_the_truth(demo_capture, tmp_path):
    detections = _truth_detections(demo_capture, tmp_path / "mine")
    out = tmp_path / "demo.txt"
    result = calibrate_demo(demo_capture, "--detections", detections, "--out", out)
    assert result.exit_code == 0, result.output
    summary = compared_with_truth(out, demo_capture)
    assert summary["coverage"] >= 0.98 and summary["wrong_ids"] == 0
    assert summary["absolute"]["mean_mm"] < 1.0


def test_bad_detection_files_name_the_file_line_and_field(demo_capture, tmp_path):
    out = tmp_path / "demo.txt"
    cases = [
        ("000001.csv", None, "000001.csv", "no detections file"),
        ("000000.csv", "x,y\n1,2\n", "000000.csv:1", "field 'u'"),
        ("000000.csv", "u,v\n10,20\n10,abc\n", "000000.csv:3", "field 'v'"),
        ("000000.csv", "u,v\n10,20\n9000,20\n", "000000.csv:3", "outside the 848x480 image"),
        ("000000.csv", "u,v,score,kind\n10,20,1,blob\n", "000000.csv:2", "field 'kind'"),
    ]
    for k, (name, text, where, what) in enumerate(cases):
        folder = _truth_detections(demo_capture, tmp_path / f"case{k}")
        if text is None:
            (folder / name).unlink()
        else:
            (folder / name).write_text(text)
        result = calibrate_demo(demo_capture, "--detections", folder, "--out", out)
        assert result.exit_code == 2, result.output
        assert where in result.output and what in result.output, result.output
        assert not out.exists()
    both = calibrate_demo(
        demo_capture, "--detections", tmp_path / "case0", "--method", "geometry", "--out", out
    )
    assert both.exit_code == 2 and "not both" in both.output


def test_right_pads_of_a_remounted_part_make_no_phantom_modules(icub_data, tmp_path):
    # the right lower leg remounted far from its URDF frames, its true pads given as the
    # user's detections: every module seen is one of the layout's, every id right
    capture = tmp_path / "capture"
    variant = Variant(remount_mm=1.6, remount_deg=2.0)
    render = RenderSettings(3, (1280, 720), seed=37, style="mixed", variant=variant)
    synth_capture(SynthCaptureRequest(capture, "right_leg_lower", render=render))
    detections = _truth_detections(capture, tmp_path / "truth_px", noise_px=0.4, seed=1)
    out = tmp_path / "rll.txt"
    result = calibrate_right_lower_leg(
        capture, icub_data, "--detections", detections, "--no-adapt", "--out", out
    )
    assert result.exit_code == 0, result.output
    summary = compared_with_truth(out, capture)
    assert summary["wrong_ids"] == 0 and summary["coverage"] >= 0.98, summary
    # and no id the part does not have (a phantom module would bring some)
    assert compared_with_truth(out, capture, seen_only=False)["extra"] == 0
