"""The robot plan (``skincal robot calibrate PLAN.toml``): every problem of a file in one
message naming its part and field; what ``plan_text`` writes reads back the same."""

from pathlib import Path

import pytest

from skincal.errors import SkincalError
from skincal.pipeline.robot_plan import PartPlan, plan_text, read_plan


def _files(tmp_path: Path) -> tuple[Path, Path]:
    capture = tmp_path / "captures" / "leg"
    capture.mkdir(parents=True)
    ini = tmp_path / "leg.ini"
    ini.write_text("[SENSORS]\n")
    return capture, ini


def test_every_problem_is_named_with_its_part_and_field(tmp_path):
    capture, ini = _files(tmp_path)
    plan = tmp_path / "PLAN.toml"
    plan.write_text(
        'robot = "iCubGazeboV2_7"\ncolour = "red"\n\n'
        '[parts.leg]\ncapture = "captures/leg"\nini = "leg.ini"\nlink = "r_lower_leg"\n'
        'anchor = "magic"\norigin_module = "three"\nprior = "old.txt"\n\n'
        '[parts.arm]\ncapture = "captures/arm"\nlink = "r_forearm"\nspeed = 3\n'
    )
    with pytest.raises(SkincalError) as caught:
        read_plan(plan)
    text = str(caught.value)
    assert str(plan) in text
    for expected in (
        "unknown field(s) colour",
        "'parts.leg.anchor': one of auto",
        "'parts.leg.origin_module': expected a module id",
        "'parts.leg.prior': no such file",
        "'parts.arm.ini': missing",
        "'parts.arm.capture': no such file or folder",
        "'parts.arm.speed': unknown",
    ):
        assert expected in text, text
    assert text.count("\n  ") == 7  # seven problems, one line each


def test_not_toml_and_no_parts_are_told(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[parts\n")
    with pytest.raises(SkincalError, match="not a TOML file"):
        read_plan(bad)
    empty = tmp_path / "empty.toml"
    empty.write_text('robot = "iCubGazeboV2_7"\n')
    with pytest.raises(SkincalError, match="no \\[parts.NAME\\] table"):
        read_plan(empty)
    with pytest.raises(SkincalError, match="no such plan file"):
        read_plan(tmp_path / "missing.toml")


def test_written_plan_reads_back_with_paths_relative_to_its_folder(tmp_path):
    capture, ini = _files(tmp_path)
    prior = tmp_path / "old.txt"
    prior.write_text("")
    parts = [
        PartPlan(
            "leg",
            capture,
            ini,
            "r_lower_leg",
            prior=str(prior),
            anchor="prior",
            origin_module=3,
            skin_thickness_mm=1.5,
        ),
        PartPlan("leg_b", capture, ini, "l_lower_leg", prior="urdf"),
    ]
    text = plan_text("iCubGazeboV2_7", None, parts, tmp_path)
    assert str(tmp_path) not in text  # relative: the folder can move
    (tmp_path / "PLAN.toml").write_text(text)
    plan = read_plan(tmp_path / "PLAN.toml")
    assert plan.robot == "iCubGazeboV2_7" and plan.urdf is None
    assert [p.name for p in plan.parts] == ["leg", "leg_b"]
    back = plan.parts[0]
    assert back.capture.resolve() == capture.resolve() and back.ini.resolve() == ini.resolve()
    assert Path(back.prior).resolve() == prior.resolve()
    assert (back.anchor, back.origin_module, back.skin_thickness_mm) == ("prior", 3, 1.5)
    assert plan.parts[1].prior == "urdf" and plan.parts[1].anchor == "auto"
