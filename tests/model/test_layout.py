from pathlib import Path

import numpy as np
import pytest

from skincal.errors import LayoutError
from skincal.model.layout import read_layout
from skincal.model.module_geometry import GUI_UNIT_M, TRIANGLE_10PAD, TRIANGLE_12PAD


def write(tmp_path: Path, body: str, name: str = "part.ini") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


HEADER = "cardid 8 9\nrobotPart test_part\nwidth 640\nheight 640\n\n[SENSORS]\n"


def test_every_shared_layout_reads_and_keeps_every_sensor(icub_data):
    files = sorted((icub_data / "skinGui").glob("*.ini"))
    assert len(files) >= 40
    types = set()
    for path in files:
        layout = read_layout(path)
        rows = [line.split() for line in path.read_text().splitlines()]
        in_sensors = False
        expected = set()
        for tokens in rows:
            if tokens and tokens[0] == "[SENSORS]":
                in_sensors = True
            elif in_sensors and tokens and not tokens[0].startswith(("#", "/")):
                expected.add(int(float(tokens[1])))
        assert {s.module_id for s in layout.sensors} == expected, path.name
        types |= {s.sensor_type for s in layout.sensors}
    # every sensor type that occurs in the shared files is read (kept even without geometry)
    assert {"triangle_10pad", "triangle", "fingertip", "palmL", "palmR", "quad16"} <= types
    assert any(t.startswith("cer_") for t in types)
    assert any(t.startswith("fingertip") and t != "fingertip" for t in types)


def test_header_and_rows(icub_data):
    layout = read_layout(icub_data / "skinGui" / "right_leg_lower.ini")
    assert layout.name == "right_leg_lower"
    assert layout.header["cardid"] == ("8", "9", "10", "11")
    assert len(layout.modules) == 38
    first = layout.module(9)
    assert (first.x, first.y, first.orientation_deg, first.mirror) == (48, -18, 0, False)


def test_unsupported_types_are_kept_and_reported(icub_data):
    layout = read_layout(icub_data / "skinGui" / "left_hand_V2_1.ini")
    assert not layout.modules and layout.other_sensors
    assert any(f.check == "unsupported-sensor-type" for f in layout.findings)


def test_duplicate_id_first_row_wins(tmp_path):
    path = write(tmp_path, HEADER + "triangle_10pad 3 0 0 0 5 0\ntriangle_10pad 3 50 50 60 5 0\n")
    layout = read_layout(path)
    assert len(layout.modules) == 1 and layout.module(3).x == 0
    assert [f.check for f in layout.findings] == ["duplicate-id"]
    assert layout.findings[0].triangles == (3,)


def test_rows_without_mirror_field(tmp_path):
    layout = read_layout(write(tmp_path, HEADER + "triangle_10pad 8 -2 34.57 180 4\n"))
    assert layout.module(8).mirror is False and layout.module(8).y == pytest.approx(34.57)


@pytest.mark.parametrize(
    "row, field",
    [
        ("triangle_10pad 3 0 abc 0 5 0", "Y"),
        ("triangle_10pad x 0 0 0 5 0", "id"),
        ("triangle_10pad 3 0 0", "orientation"),
        ("triangle_10pad 3 0 0 0 5 2", "mirror"),
        ("triangle_10pad 3.5 0 0 0 5 0", "id"),
    ],
)
def test_malformed_row_names_file_line_and_field(tmp_path, row, field):
    path = write(tmp_path, HEADER + "triangle_10pad 1 0 0 0 5 0\n" + row + "\n")
    with pytest.raises(LayoutError) as info:
        read_layout(path)
    assert info.value.path == path and info.value.line == 8 and info.value.field == field
    assert str(path) in str(info.value) and ":8:" in str(info.value)


def test_missing_sensors_section_and_missing_file(tmp_path):
    with pytest.raises(LayoutError, match=r"no \[SENSORS\] section"):
        read_layout(write(tmp_path, "cardid 1\nrobotPart x\n"))
    with pytest.raises(LayoutError, match="no sensor rows"):
        read_layout(write(tmp_path, HEADER))
    with pytest.raises(LayoutError, match="not found"):
        read_layout(tmp_path / "absent.ini")


def test_module_geometry_matches_the_reference_csv(icub_data):
    for geometry, name in (
        (TRIANGLE_10PAD, "triangle_10pad.csv"),
        (TRIANGLE_12PAD, "triangle_12pad.csv"),
    ):
        rows = [
            line.split(",")
            for line in (icub_data / name).read_text().splitlines()
            if line and not line.startswith("#") and not line.startswith("index")
        ]
        offsets = np.array([[float(r[1]), float(r[2])] for r in rows])
        kinds = [r[3] for r in rows]
        np.testing.assert_allclose(geometry.offsets_gui, offsets)
        assert [k.value for k in geometry.kinds] == kinds
        np.testing.assert_allclose(geometry.radii_gui, [float(r[4]) for r in rows])


def test_pad_pitch_on_the_robot():
    # neighbouring pads of the 10-pad module are 6.533 mm apart on the robot (README fact)
    offsets = TRIANGLE_10PAD.offsets_m
    d = np.linalg.norm(offsets[3] - offsets[0])
    assert d == pytest.approx(6.533e-3, abs=2e-6)
    assert pytest.approx(1.016e-3) == GUI_UNIT_M
    assert list(TRIANGLE_10PAD.thermal_pads) == [6, 10]


def test_mirror_flips_x_before_rotation():
    plain = TRIANGLE_10PAD.placed_gui(0, 0, 90, False)
    mirrored = TRIANGLE_10PAD.placed_gui(0, 0, 90, True)
    # pad 0 at (+6.43, 0): rotated 90 -> (0, 6.43); mirrored first -> (-6.43, 0) -> (0, -6.43)
    np.testing.assert_allclose(plain[0], [0, 6.43], atol=1e-9)
    np.testing.assert_allclose(mirrored[0], [0, -6.43], atol=1e-9)
