from pathlib import Path

import numpy as np
import pytest

from skincal.errors import PositionsError, SkincalError
from skincal.model.positions import format_value, read_positions, write_positions


def all_position_files(icub_data):
    return sorted((icub_data / "positions").glob("*.txt")) + sorted(
        (icub_data / "history").glob("*.txt")
    )


def test_every_shared_file_reads(icub_data):
    files = all_position_files(icub_data)
    assert len(files) >= 20
    for path in files:
        pf = read_positions(path)
        lines = [text for text in path.read_text().splitlines() if text.strip()]
        start = next(i for i, text in enumerate(lines) if text.strip() == "[calibration]")
        assert pf.n_rows == len(lines) - start - 1, path.name
        assert pf.name == lines[0].split()[1]
        assert len(pf.taxel2repr) > 0


def test_round_trip_preserves_every_value(icub_data, tmp_path):
    for path in all_position_files(icub_data):
        pf = read_positions(path)
        out = write_positions(pf, tmp_path / path.name)
        back = read_positions(out)
        assert back.name == pf.name and back.spatial_sampling == pf.spatial_sampling
        assert np.array_equal(back.taxel2repr, pf.taxel2repr)
        assert np.array_equal(back.positions, pf.positions)
        assert np.array_equal(back.normals, pf.normals)
        assert back.header == pf.header


def test_values_are_written_in_the_robot_style():
    assert format_value(0.012424) == "0.012424"
    assert format_value(-0.0308) == "-0.030800"
    assert float(format_value(1.23456789e-3)) == 1.23456789e-3


def test_multiline_taxel2repr_and_comments(tmp_path):
    path = tmp_path / "p.txt"
    path.write_text(
        "name r_foot   // the link\nspatial_sampling taxel\ntaxel2Repr ( 3 3\n -2 -1 )\n"
        "[calibration]\n0.1 0.2 0.3 0 0 1\n0 0 0 0 0 0\n0 0 0 0 0 0\n0 0 0 0 0 0\n"
    )
    pf = read_positions(path)
    assert pf.name == "r_foot" and pf.taxel2repr.tolist() == [3, 3, -2, -1]
    assert pf.used_rows.tolist() == [True, False, False, False]


@pytest.mark.parametrize(
    "body, field, line",
    [
        ("name a\ntaxel2Repr ( 1 )\n[calibration]\n0.1 0.2 0.3 0 0\n", "row", 4),
        ("name a\ntaxel2Repr ( 1 )\n[calibration]\n0.1 x 0.3 0 0 1\n", "y", 4),
        ("name a\ntaxel2Repr ( 1 )\n", "[calibration]", None),
        ("taxel2Repr ( 1 )\n[calibration]\n0 0 0 0 0 0\n", "name", None),
        ("name a\ntaxel2Repr ( 1 a )\n[calibration]\n0 0 0 0 0 0\n", "taxel2Repr", 2),
        ("name a\ntaxel2Repr 1 2\n[calibration]\n0 0 0 0 0 0\n", "taxel2Repr", 2),
        ("name a\ntaxel2Repr ( 1 )\n[calibration]\n", "[calibration]", None),
        ("name a\n[other]\n", "section", 2),
    ],
)
def test_malformed_files_name_file_line_and_field(tmp_path, body, field, line):
    path = tmp_path / "bad.txt"
    path.write_text(body)
    with pytest.raises(PositionsError) as info:
        read_positions(path)
    assert info.value.field == field and info.value.line == line and info.value.path == path


def test_truncated_shared_file_fails_cleanly(icub_data, tmp_path):
    text = (icub_data / "positions" / "right_leg_lower.txt").read_text()
    path = tmp_path / "truncated.txt"
    path.write_text(text[: len(text) // 2].rsplit(" ", 1)[0])  # cut inside a row
    with pytest.raises(PositionsError) as info:
        read_positions(path)
    assert info.value.line is not None and info.value.field == "row"


def test_writer_never_overwrites_an_input(tmp_path, icub_data):
    source = tmp_path / "in.txt"
    source.write_text((icub_data / "positions" / "right_foot.txt").read_text())
    pf = read_positions(source)
    before = source.read_text()
    with pytest.raises(SkincalError, match="overwrite"):
        write_positions(pf, source, protect=(source,))
    assert source.read_text() == before
    assert not [p for p in Path(tmp_path).iterdir() if p.name.startswith(".")]
