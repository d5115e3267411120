"""The command contract: outputs, exit codes, and one-line messages for bad input."""

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from skincal.cli.app import app
from skincal.model.demo import demo_layout, demo_layout_path
from skincal.model.positions import read_positions

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def test_lint_json_finds_the_real_swap(icub_data):
    result = run(
        "lint",
        "--ini",
        icub_data / "skinGui" / "right_leg_lower.ini",
        "--positions",
        icub_data / "positions" / "right_leg_lower.txt",
        "--robot",
        "iCubGazeboV2_7",
        "--json",
    )
    assert result.exit_code == 0
    document = json.loads(result.stdout)
    for finding in document["findings"]:
        assert set(finding) >= {"severity", "check", "triangles", "message"}
        assert finding["severity"] in ("error", "warning", "info")
    swaps = [f for f in document["findings"] if f["check"] == "position-swap"]
    assert swaps and set(swaps[0]["triangles"]) == {43, 46}


def test_lint_strict_exits_1_on_errors_and_human_table(icub_data):
    args = [
        "lint",
        "--ini",
        icub_data / "skinGui" / "right_leg_lower.ini",
        "--positions",
        icub_data / "history" / "right_leg_lower.5957d5e25.txt",
    ]
    plain = run(*args)
    assert plain.exit_code == 0 and "orientation" in plain.stdout and "error(s)" in plain.stdout
    assert run(*args, "--strict").exit_code == 1


def test_lint_of_upper_legs_finds_short_taxel2repr(icub_data):
    result = run(
        "lint",
        "--ini",
        icub_data / "skinGui" / "right_leg_upper.ini",
        "--positions",
        icub_data / "positions" / "right_leg_upper.txt",
        "--json",
    )
    checks = {f["check"]: f for f in json.loads(result.stdout)["findings"]}
    assert checks["taxel2repr-length"]["severity"] == "error"


def test_lint_of_torso_finds_collapsed_modules(icub_data):
    result = run(
        "lint",
        "--ini",
        icub_data / "skinGui" / "torso.ini",
        "--positions",
        icub_data / "positions" / "torso.txt",
        "--json",
    )
    checks = {f["check"] for f in json.loads(result.stdout)["findings"]}
    assert "collapsed-module" in checks


def test_model_export_writes_a_file_the_robot_reads(icub_data, tmp_path):
    out = tmp_path / "right_leg_lower.txt"
    result = run(
        "model",
        "export",
        "--ini",
        icub_data / "skinGui" / "right_leg_lower.ini",
        "--robot",
        "iCubGazeboV2_7",
        "--link",
        "r_lower_leg",
        "--out",
        out,
        "--repair",  # the URDF's 43/46 swap (tests/cli/test_cli.py::test_model_export_mirrored)
    )
    assert result.exit_code == 0, result.stdout
    pf = read_positions(out)
    reference = read_positions(icub_data / "positions" / "right_leg_lower.txt")
    assert pf.name == "r_lower_leg" and pf.n_rows == reference.n_rows == len(pf.taxel2repr)
    # taxel2Repr as the robot expects it, for the modules both files calibrate
    common = np.intersect1d(pf.module_ids, reference.module_ids)
    rows = np.concatenate([np.arange(m * 12, m * 12 + 12) for m in common])
    assert np.array_equal(pf.taxel2repr[rows], reference.taxel2repr[rows])
    np.testing.assert_allclose(np.linalg.norm(pf.normals[pf.used_rows], axis=1), 1.0, atol=1e-5)
    sidecar = (tmp_path / "right_leg_lower.taxels.csv").read_text().splitlines()
    assert sidecar[0].startswith(
        "taxel_id,module_id,x,y,z,nx,ny,nz,n_views,std_mm,confidence,source"
    )
    assert len(sidecar) - 1 == int(pf.used_rows.sum())


def test_model_export_mirrored(icub_data, tmp_path):
    """The builder does not carry the URDF's 43/46 swap into a mirrored file: it stops and
    names the swap, or exchanges the frames back with --repair; then every mirrored module
    lies within 4 mm of the CAD-based left_leg_lower.txt (the swap mirrored put modules 38
    and 41 about 17 mm off)."""
    from skincal.pipeline.compare_jobs import compare_job

    out = tmp_path / "left.txt"
    args = [
        "model",
        "export",
        "--ini",
        icub_data / "skinGui" / "left_leg_lower.ini",
        "--link",
        "l_lower_leg",
        "--mirror-from",
        "r_lower_leg",
        "--mirror-ini",
        icub_data / "skinGui" / "right_leg_lower.ini",
        "--out",
        out,
    ]
    refused = run(*args)
    assert refused.exit_code == 2 and not out.exists()
    assert "swap of modules [43, 46]" in refused.output and "--repair" in refused.output
    result = run(*args, "--repair")
    assert result.exit_code == 0, result.stdout
    assert read_positions(out).name == "l_lower_leg"
    comparison, _ = compare_job(out, icub_data / "positions" / "left_leg_lower.txt")
    worst = {m["module"]: m["max_mm"] for m in comparison.per_module()}
    assert {38, 41} <= set(worst) and len(worst) >= 35
    assert max(worst.values()) <= 4.0, worst
    # 'model show' tells what was exchanged
    shown = run("model", "show", *[str(a) for a in args[2:-2]], "--repair")
    assert "repaired-frames" in shown.stdout


def test_model_show_and_plot(tmp_path):
    result = run("model", "show", "--ini", demo_layout_path())
    assert result.exit_code == 0 and "12 modules" in result.stdout
    for name in ("layout.png", "layout.html"):
        result = run("model", "plot", "--ini", demo_layout_path(), "--out", tmp_path / name)
        assert result.exit_code == 0, result.output
    image = cv2.imread(str(tmp_path / "layout.png"))
    assert image is not None and min(image.shape[:2]) >= 300
    page = (tmp_path / "layout.html").read_text()
    layout = demo_layout()
    labels = [f"taxel {m * 12 + 3} (module {m}, pad 3)" for m in layout.module_ids]
    assert "plotly" in page and all(label in page for label in labels)


def test_model_export_from_positions_and_refusal_to_overwrite_input(icub_data, tmp_path):
    source = tmp_path / "right_foot.txt"
    source.write_text((icub_data / "positions" / "right_foot.txt").read_text())
    before = source.read_text()

    def export(out):
        ini = icub_data / "skinGui" / "right_foot.ini"
        return run("model", "export", "--ini", ini, "--positions", source, "--out", out)

    result = export(source)
    assert result.exit_code == 2 and "overwrite" in result.stderr
    assert source.read_text() == before
    out = tmp_path / "with_normals.txt"
    assert export(out).exit_code == 0
    written = read_positions(out)
    np.testing.assert_array_equal(written.positions, read_positions(source).positions)
    # thermal pads (pads 6 and 10 of every module) are -2 in taxel2Repr, with zero rows
    modules = written.module_ids
    thermal = np.r_[modules * 12 + 6, modules * 12 + 10]
    assert (written.taxel2repr[thermal] == -2).all()
    assert not written.used_rows[thermal].any()
    linted = run("lint", "--positions", out, "--json")
    assert "taxel2repr-content" not in {f["check"] for f in json.loads(linted.stdout)["findings"]}


BAD_INI = {
    "non-numeric": "[SENSORS]\ntriangle_10pad 3 0 zero 0 5 0\n",
    "truncated": "[SENSORS]\ntriangle_10pad 3 0\n",
    "no-section": "cardid 1 2\n",
    "wrong-type": "[SENSORS]\ntriangle_10pad 3 0 0 0 5 yes\n",
}


@pytest.mark.parametrize("case", sorted(BAD_INI))
def test_bad_layout_gives_one_line_and_exit_2(tmp_path, case):
    path = tmp_path / f"{case}.ini"
    path.write_text(BAD_INI[case])
    result = run("model", "show", "--ini", path)
    assert result.exit_code == 2
    message = result.stderr.strip()
    assert str(path.name) in message and "Traceback" not in message
    assert len(message.splitlines()) <= 2  # one message (rich may wrap a long line)


def test_bad_positions_and_wrong_link(icub_data, tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("name r_foot\ntaxel2Repr ( 3 )\n[calibration]\n0.1 0.2\n")
    result = run("lint", "--positions", bad)
    assert result.exit_code == 2 and "bad.txt:4" in result.stderr
    result = run(
        "model",
        "export",
        "--ini",
        icub_data / "skinGui" / "right_leg_lower.ini",
        "--link",
        "r_lower_legg",
        "--out",
        tmp_path / "x.txt",
    )
    assert result.exit_code == 2 and "r_lower_legg" in result.stderr
    assert not (tmp_path / "x.txt").exists()
    result = run(
        "lint",
        "--positions",
        icub_data / "positions" / "right_leg_lower.txt",
        "--link",
        "l_lower_leg",
    )
    assert result.exit_code == 2 and "not in 'l_lower_leg'" in result.stderr


def test_demo(tmp_path):
    result = run("demo", "--out", tmp_path / "demo")
    assert result.exit_code == 0, result.stdout
    assert "anchor: markers" in result.stdout and "wrong ids 0" in result.stdout
    out = tmp_path / "demo"
    for name in (
        "model/demo_part.txt",
        "calibration/demo_part.txt",
        "calibration/demo_part.taxels.csv",
        "calibration/report/report.html",
        "calibration/report/taxels_3d.png",
        "compare/report.html",
        "compare/error_histogram.png",
    ):
        assert (out / name).exists(), name
    # the numbers it prints are the comparison with the truth, and they meet the targets
    summary = json.loads((out / "compare" / "comparison.json").read_text())
    assert summary["coverage"] >= 0.98 and summary["absolute"]["mean_mm"] < 1.0


def test_detect_geometry_on_a_plain_photo(tmp_path):
    """``detect --method geometry`` on a colour photo with no depth and no intrinsics."""
    import cv2

    from drawn_pads import drawn_skin, matched

    image, centres, radius = drawn_skin("outlined", 24.0, seed=11)
    photo = tmp_path / "photo.jpg"
    cv2.imwrite(str(photo), image[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
    result = run(
        "detect", photo, "--method", "geometry", "--pad-px", 2 * radius, "--out", tmp_path / "out"
    )
    assert result.exit_code == 0, result.output
    found = np.loadtxt(tmp_path / "out" / "000000.csv", delimiter=",", skiprows=1, usecols=(0, 1))
    recall, precision, _ = matched(found, centres, 24.0)
    assert recall >= 0.95 and precision >= 0.95


def test_detect_geometry_bad_pad_size_is_a_user_error(tmp_path):
    result = run(
        "detect", tmp_path, "--method", "geometry", "--pad-px", "0.5", "--out", tmp_path / "o"
    )
    assert result.exit_code == 2 and "--pad-px" in result.output


def test_detect_adapt_on_photos_and_its_refusal(tmp_path):
    """``detect --method geometry --adapt``: the network tuned on the photos' own pads; a
    photo with no pads to tune on is refused with one line."""
    import cv2

    from drawn_pads import drawn_skin, matched

    image, centres, radius = drawn_skin("darker", 30.0, seed=12)
    photo = tmp_path / "photo.png"
    cv2.imwrite(str(photo), image[:, :, ::-1])
    out = tmp_path / "out"
    result = run(
        "detect", photo, "--method", "geometry", "--pad-px", 2 * radius, "--adapt", "--out", out
    )
    assert result.exit_code == 0, result.output
    found = np.loadtxt(out / "000000.csv", delimiter=",", skiprows=1, usecols=(0, 1))
    recall, precision, _ = matched(found, centres, 30.0)
    assert recall >= 0.9 and precision >= 0.95, (recall, precision)
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((120, 160, 3), 128, np.uint8))
    refused = run("detect", blank, "--method", "geometry", "--adapt", "--out", tmp_path / "o2")
    assert refused.exit_code == 2 and "--adapt" in refused.output
    assert not (tmp_path / "o2").exists()
