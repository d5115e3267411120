"""Property: every reader of a file skincal reads answers any bytes with its result or a
``SkincalError``, never another exception; and the commands answer with exit 2 and one line.

Inputs are drawn by Hypothesis from valid files mutated (bytes replaced, inserted or cut;
numbers swapped for odd ones; lines dropped or repeated; other encodings) and, for JSON, from
documents of the right keys holding values of any type. Bounded to stay a few seconds each;
``benchmarks/fuzz_readers.py`` runs 10^5 inputs.
"""

import json

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from skincal.anchor.markers import read_markers
from skincal.capture.folder import read_capture
from skincal.cli.app import app
from skincal.detect.detections_file import read_detections
from skincal.detect.detector import TaxelDetector, default_weights_path
from skincal.errors import SkincalError
from skincal.model.builders import flat_model_from_layout
from skincal.model.demo import demo_layout, demo_layout_path
from skincal.model.layout import read_layout
from skincal.model.lint import lint
from skincal.model.positions import positions_text, read_positions
from skincal.pipeline.compare_jobs import read_taxels, visible_ids

EXAMPLES = settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    database=None,  # the CI machine starts clean; no example file in the tree
)
ODD = ["nan", "inf", "-inf", "1e400", "99999999999999999999", "", "--1", "\u00b2", "1e20", "-0"]

POSITIONS = positions_text(flat_model_from_layout(demo_layout()).to_positions_file()).encode()
LAYOUT = demo_layout_path().read_bytes()
POINTS = b"marker_id,x,y,z\n0,0.01,0.02,0.03\n1,0.02,0.0,0.1\n2,-0.05,0.01,0.0\n"
DETECTIONS = b"u,v,score,kind\n3.5,4.0,0.9,taxel\n10.0,7.25,0.5,thermal\n"
INTRINSICS = {"width": 16, "height": 12, "intrinsic_matrix": [20, 0, 0, 0, 20, 0, 8, 6, 1]}
TRUTH = {
    "link": "demo_link",
    "taxels": [{"id": i, "p_link": [0.01 * i, 0.0, 0.02]} for i in range(4)],
    "frames": [{"visible": [{"id": i, "incidence_deg": 10.0 * i} for i in range(4)]}],
}


@st.composite
def mutated(draw, valid: bytes):
    """``valid`` with a few edits: bytes, numbers, lines, encodings."""
    data = valid
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["bytes", "insert", "cut", "number", "line", "encoding"]))
        at = draw(st.integers(0, len(data)))
        if kind == "bytes":
            data = data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at + 1 :]
        elif kind == "insert":
            junk = draw(st.sampled_from([b"[" * 200, b"(" * 50, b"9" * 5000, b"\x00", b"\r\n"]))
            data = data[:at] + junk + data[at:]
        elif kind == "cut":
            data = data[:at]
        elif kind == "number":
            digits = [i for i in range(len(data)) if data[i : i + 1].isdigit()]
            if digits:
                i = draw(st.sampled_from(digits))
                data = data[:i] + draw(st.sampled_from(ODD)).encode() + data[i + 1 :]
        elif kind == "line":
            lines = data.split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            lines[i : i + 1] = [] if draw(st.booleans()) else [lines[i]] * 2
            data = b"\n".join(lines)
        else:
            data = draw(
                st.sampled_from(
                    [data.decode("utf-8", "replace").encode("utf-16"), b"\xef\xbb\xbf" + data]
                )
            )
    return data


JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.integers(min_value=-(10**30), max_value=10**30)
    | st.text(max_size=8),
    lambda children: (
        st.lists(children, max_size=17) | st.dictionaries(st.text(max_size=5), children, max_size=4)
    ),
    max_leaves=30,
)


@st.composite
def json_document(draw, valid: dict):
    """``valid`` with some of its values (at any depth) replaced by any JSON value."""
    document = json.loads(json.dumps(valid))

    def walk(node):
        items = node.items() if isinstance(node, dict) else enumerate(node)
        for key, value in list(items):
            if draw(st.integers(0, 5)) == 0:
                node[key] = draw(JSON_VALUES)
            elif isinstance(value, dict | list):
                walk(value)

    walk(document)
    if draw(st.integers(0, 9)) == 0:
        document = draw(JSON_VALUES)
    return json.dumps(document).encode()


def json_inputs(valid: dict):
    return json_document(valid) | mutated(json.dumps(valid).encode())


def answers(reader, path):
    """The reader returns or raises ``SkincalError``; anything else fails the test."""
    try:
        reader(path)
    except SkincalError as exc:
        assert str(exc)  # the message is there to print


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def capture_with(root, intrinsics: bytes | None = None, poses: bytes | None = None):
    for sub in ("color", "depth"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    (root / "intrinsic.json").write_bytes(intrinsics or json.dumps(INTRINSICS).encode())
    color = np.zeros((12, 16, 3), np.uint8)
    for index in range(2):
        cv2.imwrite(str(root / "color" / f"{index:06d}.png"), color)
        cv2.imwrite(str(root / "depth" / f"{index:06d}.png"), np.full((12, 16), 400, np.uint16))
    (root / "poses.json").unlink(missing_ok=True)
    if poses is not None:
        (root / "poses.json").write_bytes(poses)
    return root


# per kind of file: the name it is written as, its drawn bytes, and the reader that must answer
READ_FILES = {
    "layout": ("part.ini", mutated(LAYOUT), lambda p: lint(layout=read_layout(p))),
    "positions": ("part.txt", mutated(POSITIONS), lambda p: lint(positions=read_positions(p))),
    "detections": ("000000.csv", mutated(DETECTIONS), lambda p: read_detections(p, 16, 12)),
    "truth": ("truth.json", json_inputs(TRUTH), lambda p: (read_taxels(p), visible_ids(p))),
}


@pytest.mark.parametrize("kind", list(READ_FILES))
@EXAMPLES
@given(data=st.data())
def test_a_file_reader_answers(folder, kind, data):
    name, contents, reader = READ_FILES[kind]
    path = folder / name
    path.write_bytes(data.draw(contents))
    answers(reader, path)


@EXAMPLES
@given(data=mutated(POINTS))
def test_markers_and_reference_csv(folder, data):
    path = folder / "points.csv"
    path.write_bytes(data)
    answers(read_markers, path)
    path.write_bytes(data.replace(b"marker_id", b"taxel_id", 1))
    answers(read_taxels, path)


@EXAMPLES
@given(data=json_inputs(INTRINSICS))
def test_intrinsics(folder, data):
    answers(read_capture, capture_with(folder / "intrinsics", intrinsics=data))


@EXAMPLES
@given(data=json_inputs({"T_link_cam": [np.eye(4).tolist(), np.eye(4).tolist()]}))
def test_poses(folder, data):
    answers(read_capture, capture_with(folder / "poses", poses=data))


@st.composite
def damaged(draw, valid: bytes):
    """``valid`` with bytes replaced or cut short: a corrupt binary file."""
    data = bytearray(valid)
    if draw(st.booleans()):
        return bytes(data[: draw(st.integers(0, len(data)))])
    for at in draw(st.lists(st.integers(0, len(data) - 1), min_size=1, max_size=30)):
        data[at] = draw(st.integers(0, 255))
    return bytes(data)


@settings(EXAMPLES, max_examples=40)
@given(data=damaged(default_weights_path().read_bytes()))
def test_detector_weights(folder, data):
    path = folder / "w.pt"
    path.write_bytes(data)
    answers(TaxelDetector.load, path)


runner = CliRunner()


@settings(EXAMPLES, max_examples=25)
@given(data=mutated(POINTS))
def test_the_cli_answers_a_bad_file_with_exit_2_and_one_line(folder, data):
    path = folder / "reference.csv"
    path.write_bytes(data.replace(b"marker_id", b"taxel_id", 1))
    result = runner.invoke(app, ["compare", str(path), str(path), "--json"])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    assert result.exit_code in (0, 2)
    if result.exit_code == 2:
        assert len(result.stderr.strip().splitlines()) <= 2
