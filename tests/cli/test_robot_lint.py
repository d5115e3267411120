"""``skincal robot lint``: every part of the robot's skinManager list, one table, and the same
findings as linting each part on its own."""

import json

import pytest
from typer.testing import CliRunner

from skincal.cli.app import app
from skincal.errors import ModelError
from skincal.model.skin_manager import read_skin_manager

runner = CliRunner()


def test_every_listed_part_is_linted_as_lint_would(icub_data):
    result = runner.invoke(
        app, ["robot", "lint", "--robot", "iCubGazeboV2_7", "--files", str(icub_data), "--json"]
    )
    assert result.exit_code == 0, result.output
    document = json.loads(result.stdout)
    parts = {p["part"]: p for p in document["parts"]}
    listed = read_skin_manager(icub_data / "skinManAll.ini").positions_files
    assert sorted(parts) == sorted(e.split("/")[-1][: -len(".txt")] for e in listed)
    assert all(p["error"] is None for p in parts.values())
    # the arms' positions files belong to the V2.7 layouts (same module set), not left_arm.ini
    assert parts["left_arm"]["layout"].endswith("left_arm_V2_7.ini")
    assert parts["left_hand_V2_1"]["layout"].endswith("left_hand_V2_1.ini")
    # the real swap of the right lower leg, as the per-file lint finds it
    alone = runner.invoke(
        app,
        [
            "lint",
            "--ini",
            str(icub_data / "skinGui" / "right_leg_lower.ini"),
            "--positions",
            str(icub_data / "positions" / "right_leg_lower.txt"),
            "--robot",
            "iCubGazeboV2_7",
            "--json",
        ],
    )
    expected = {(f["check"], f["message"]) for f in json.loads(alone.stdout)["findings"]}
    found = {(f["check"], f["message"]) for f in parts["right_leg_lower"]["findings"]}
    assert found == expected and any(check == "position-swap" for check, _ in found)
    # the list itself: skinManAll.ini breaks its taxelPositionFiles list on one line
    assert [f["check"] for f in document["findings"]] == ["list-continuation"]


def test_strict_exits_1_and_a_missing_folder_is_a_user_error(icub_data, tmp_path):
    args = ["robot", "lint", "--robot", "iCubGazeboV2_7", "--files", str(icub_data), "--no-mesh"]
    assert runner.invoke(app, args + ["--strict"]).exit_code == 1
    missing = runner.invoke(app, ["robot", "lint", "--files", str(tmp_path / "nothing")])
    assert missing.exit_code == 2 and "--files" in missing.stderr


def test_the_skin_manager_list_and_its_mistakes(tmp_path):
    path = tmp_path / "skinMan.ini"
    path.write_text(
        "% a comment\ntaxelPositionFiles ( positions/a.txt \\\n  positions/b.txt\n"
        "  positions/c.txt )\n"
    )
    config = read_skin_manager(path)
    assert config.positions_files == ("positions/a.txt", "positions/b.txt", "positions/c.txt")
    assert [f.check for f in config.findings] == ["list-continuation"]
    assert "line 3" in config.findings[0].message
    path.write_text("robot icub\n")
    with pytest.raises(ModelError, match="taxelPositionFiles"):
        read_skin_manager(path)
    path.write_text("taxelPositionFiles ( a.txt \\\n b.txt \\\n")
    with pytest.raises(ModelError, match="not closed"):
        read_skin_manager(path)
