"""``skincal robot demo`` and ``skincal robot calibrate`` on a reduced plan: the part is
calibrated to its truth, the whole-robot report carries its taxels, a broken part fails alone
(exit 1), and a part done before with the same inputs is not calibrated again."""

import json
import re

import pytest
from typer.testing import CliRunner

from skincal.cli.app import app
from skincal.pipeline.compare_jobs import read_taxels, visible_ids
from skincal.pipeline.robot_calibrate import inputs_digest
from skincal.pipeline.robot_plan import read_plan

runner = CliRunner()


@pytest.fixture(scope="module")
def demo(icub_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("robot_demo")
    result = runner.invoke(app, ["robot", "demo", "--out", str(out), "--part", "left_forearm"])
    assert result.exit_code == 0, result.output
    return out


def test_demo_part_is_calibrated_to_its_truth_and_drawn_on_the_robot(demo):
    calibration = demo / "calibration"
    summary = json.loads((calibration / "summary.json").read_text())
    (part,) = summary["parts"]
    assert part["name"] == "left_forearm" and part["status"] == "done"
    truth = demo / "captures" / "left_forearm" / "truth.json"
    seen = visible_ids(truth)
    result = read_taxels(calibration / "positions" / "left_forearm.txt")
    assert result.frame == "l_forearm"
    # against the twin's truth: every taxel the views saw, none under a wrong id
    assert part["comparison"]["coverage"] >= 0.98 and part["comparison"]["wrong_ids"] == 0
    assert len(set(seen) & set(result.ids)) >= 0.98 * len(seen)
    page = (calibration / "report" / "index.html").read_text()
    drawn = {int(t) for t in re.findall(r"left_forearm taxel (\d+)", page)}
    assert drawn == set(int(t) for t in result.ids)
    assert 'href="left_forearm/report.html"' in page
    part_page = (calibration / "report" / "left_forearm" / "report.html").read_text()
    assert {int(t) for t in re.findall(r"taxel (\d+) \(module", part_page)} == drawn
    assert len(page.encode()) < 20e6  # the report's size target


def test_a_broken_part_fails_alone_and_a_done_part_is_skipped(demo):
    plan_path = demo / "PLAN.toml"
    text = plan_path.read_text()
    broken = text.split("[parts.left_forearm]")[1].replace(
        'link = "l_forearm"', 'link = "l_no_such"'
    )
    bigger = demo / "PLAN2.toml"
    bigger.write_text(text + "\n[parts.left_forearm_typo]" + broken)
    plan = read_plan(bigger)
    # the same inputs, the same digest; another link, another digest
    assert inputs_digest(plan, plan.parts[0]) == inputs_digest(
        read_plan(plan_path), read_plan(plan_path).parts[0]
    )
    assert inputs_digest(plan, plan.parts[0]) != inputs_digest(plan, plan.parts[1])
    result = runner.invoke(
        app, ["robot", "calibrate", str(bigger), "--out", str(demo / "calibration"), "--jobs", "2"]
    )
    assert result.exit_code == 1, result.output
    summary = json.loads((demo / "calibration" / "summary.json").read_text())
    status = {p["name"]: p for p in summary["parts"]}
    assert status["left_forearm"]["status"] == "resumed"
    assert status["left_forearm_typo"]["status"] == "failed"
    assert "l_no_such" in status["left_forearm_typo"]["error"]
    assert not (demo / "calibration" / "positions" / "left_forearm_typo.txt").exists()
    page = (demo / "calibration" / "report" / "index.html").read_text()
    assert "failed: left_forearm_typo" in page
