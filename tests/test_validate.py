"""The validation layer every reader goes through: each bad input names its file, line and
field."""

import numpy as np
import pytest

from skincal.errors import CaptureError, SkincalError
from skincal.validate import (
    check_array,
    check_number,
    check_rgb,
    check_rigid,
    csv_rows,
    load_json,
    parse_number,
    read_text,
)


def test_text_is_utf8_with_its_bom_dropped(tmp_path):
    path = tmp_path / "a.csv"
    path.write_bytes(b"\xef\xbb\xbfid,x\r\n1,2\r\n")
    assert read_text(path).splitlines() == ["id,x", "1,2"]


@pytest.mark.parametrize(
    "data, message",
    [
        ("id,x\n".encode("utf-16"), "UTF-16"),
        (b"id,x\n1,2\n3,\xff\n", r":3: field 'encoding': byte 0xff is not UTF-8"),
    ],
)
def test_text_that_is_not_utf8_is_refused_naming_the_line(tmp_path, data, message):
    path = tmp_path / "a.csv"
    path.write_bytes(data)
    with pytest.raises(CaptureError, match=message):
        read_text(path, error=CaptureError)


def test_a_file_above_the_size_limit_is_refused(tmp_path):
    path = tmp_path / "big.json"
    path.write_bytes(b" " * 2000)
    with pytest.raises(SkincalError, match="2000 bytes"):
        read_text(path, max_bytes=1000)


@pytest.mark.parametrize(
    "text, message",
    [
        ("[" * 100_000, "nested more than 32 deep"),
        ('{"fx": 1,\n "fy": }', r":2: not valid JSON"),
        ('{"a": 1' + "0" * 5000 + "}", "not valid JSON"),
    ],
)
def test_json_guards(tmp_path, text, message):
    path = tmp_path / "x.json"
    path.write_text(text)
    with pytest.raises(SkincalError, match=message):
        load_json(path)


def test_brackets_inside_strings_are_not_nesting(tmp_path):
    path = tmp_path / "x.json"
    path.write_text('{"name": "' + "[" * 100 + '"}')
    assert load_json(path) == {"name": "[" * 100}


def test_csv_rows_name_the_line_and_field(tmp_path):
    rows = list(csv_rows("u,v\n1,2\n\n3,4\n", "f.csv", ("u", "v")))
    assert rows == [(2, {"u": "1", "v": "2"}), (4, {"u": "3", "v": "4"})]
    with pytest.raises(SkincalError, match=r"f.csv:1: field 'v': expected a header u,v"):
        list(csv_rows("u,w\n1,2\n", "f.csv", ("u", "v")))
    with pytest.raises(SkincalError, match=r"f.csv:3: a line of 5002 characters"):
        list(csv_rows("u,v\n1,2\n1," + "9" * 5000 + "\n", "f.csv", ("u", "v")))


@pytest.mark.parametrize(
    "text, integer, message",
    [
        ("nan", False, "finite"),
        ("1e400", False, "finite"),
        ("", False, "expected a number, got ''"),
        ("--1", True, "expected a number, got '--1'"),
        ("\u00b2", True, "expected a number"),
        ("99999999999999999999", True, "within 32 bits"),
        ("1e20", True, "within 32 bits"),
        ("2.5", True, "integer"),
    ],
)
def test_numbers_from_text(text, integer, message):
    with pytest.raises(SkincalError, match=message):
        parse_number(text, path="f.ini", field="id", line=4, integer=integer)


def test_good_numbers_from_text():
    assert parse_number(" 7 ", path=None, field="id", integer=True) == 7
    assert parse_number("3.0", path=None, field="id", integer=True) == 3
    assert parse_number("-1.5e-3", path=None, field="x") == -1.5e-3


@pytest.mark.parametrize("value", ["640px", True, None, [1], {"a": 1}, float("inf"), 10**400])
def test_json_values_that_are_not_finite_numbers(value):
    with pytest.raises(SkincalError, match="field 'width'"):
        check_number(value, path="intrinsic.json", field="width")


def test_ranges():
    with pytest.raises(SkincalError, match="must be >= 1"):
        check_number(0.5, path=None, field="fx", minimum=1)
    with pytest.raises(SkincalError, match="must be <= 10"):
        check_number(11, path=None, field="n", maximum=10)


@pytest.mark.parametrize(
    "value, message",
    [
        ([[1, 2], [3]], "found 1 entries where 2 were due"),
        ([[1, 2], [3, "4"]], "expected a number"),
        ([[1, 2]], "found 1 entries where 2 were due"),
        (5, "found 5 where 2 were due"),
    ],
)
def test_arrays_of_exact_shape(value, message):
    with pytest.raises(SkincalError, match=message):
        check_array(value, (2, 2), path="p.json", field="T")
    assert check_array([[1, 2], [3, 4]], (2, 2), path=None, field="T").shape == (2, 2)


def test_rigid_transforms():
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = q, (0.1, -0.2, 0.4)
    assert np.allclose(check_rigid(T.tolist(), path=None, field="T"), T)
    for bad in (T * 2, np.diag([1, 1, -1, 1]), T[:3], np.full((4, 4), 1e308)):
        with pytest.raises(SkincalError):
            check_rigid(bad.tolist(), path="poses.json", field="T_link_cam[0]")


def test_check_rgb_names_the_argument():
    check_rgb(np.zeros((4, 5, 3), np.uint8))
    with pytest.raises(ValueError, match="color must be"):
        check_rgb(np.zeros((4, 5), np.uint8))
    with pytest.raises(ValueError, match="image must be"):
        check_rgb(np.zeros((4, 5, 3), np.float32), "image")
