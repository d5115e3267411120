"""Constructions with known answers: the demo part on its cylinder, with faults put in."""

import numpy as np
import pytest

from skincal.geometry.transforms import apply_transform
from skincal.model.builders import (
    flat_model_from_layout,
    model_from_module_frames,
    model_from_positions,
)
from skincal.model.demo import DEMO_FRAME, demo_layout, demo_layout_path, demo_module_frames
from skincal.model.layout import read_layout
from skincal.model.lint import lint
from skincal.model.positions import PositionsFile, read_positions, write_positions


@pytest.fixture(scope="module")
def layout():
    return demo_layout()


def tangent_truth(layout, frames):
    """Pads of each module on the tangent plane of its true frame (x = layout x)."""
    truth = {}
    for sensor in layout.modules:
        offsets = (sensor.pads_gui() - sensor.xy) * sensor.geometry.gui_unit_m
        truth[sensor.module_id] = apply_transform(
            frames[sensor.module_id], np.c_[offsets, np.zeros(len(offsets))]
        )
    return truth


@pytest.mark.parametrize("seed", range(3))
def test_in_plane_angles_are_resolved_whatever_the_frames_x_axes(layout, seed):
    rng = np.random.default_rng(seed)
    scrambled = {m: rng.uniform(-np.pi, np.pi) for m in layout.module_ids}
    model = model_from_module_frames(
        layout, demo_module_frames(layout, x_axis_offsets_rad=scrambled), DEMO_FRAME
    )
    truth = tangent_truth(layout, demo_module_frames(layout))
    for module, expected in truth.items():
        rows = model.module_rows(module)
        assert np.linalg.norm(model.positions[rows] - expected, axis=1).max() < 0.25e-3, module
    assert model.thermal.sum() == 2 * len(layout.modules)
    assert set(model.taxel_ids[model.pads == 3]) == {m * 12 + 3 for m in layout.module_ids}


def test_flat_model_is_the_layout_in_metres(layout):
    model = flat_model_from_layout(layout)
    assert model.frame == "layout" and np.all(model.positions[:, 2] == 0)
    sensor = layout.module(9)
    rows = model.module_rows(9)
    np.testing.assert_allclose(model.positions[rows, :2], sensor.pads_gui() * 1.016e-3)
    np.testing.assert_allclose(model.normals, np.tile([0, 0, 1.0], (len(model.normals), 1)))


def demo_positions(layout) -> PositionsFile:
    model = model_from_module_frames(layout, demo_module_frames(layout), DEMO_FRAME)
    return model.to_positions_file(192)


def with_rows(pf: PositionsFile, positions: np.ndarray) -> PositionsFile:
    return PositionsFile(
        pf.name, pf.spatial_sampling, pf.taxel2repr.copy(), positions, pf.normals.copy()
    )


def checks(report):
    return {f.check: set(f.triangles) for f in report.findings}


def test_clean_construction_has_no_errors(layout):
    pf = demo_positions(layout)
    report = lint(layout, pf)
    assert not report.errors, [f.message for f in report.errors]


def test_swapped_modules_are_diagnosed_as_a_swap(layout):
    pf = demo_positions(layout)
    p = pf.positions.copy()
    a, b = 2, 10  # not neighbours
    p[a * 12 : (a + 1) * 12], p[b * 12 : (b + 1) * 12] = (
        pf.positions[b * 12 : (b + 1) * 12],
        pf.positions[a * 12 : (a + 1) * 12],
    )
    found = checks(lint(layout, with_rows(pf, p)))
    assert found.get("layout-swap") == {a, b}


def test_module_rotated_by_120_degrees_is_found(layout):
    pf = demo_positions(layout)
    p = pf.positions.copy()
    module = 9
    rows = np.arange(module * 12, module * 12 + 12)
    centre = p[module * 12 + 3]
    # rotate the module's rows by 120 degrees about its normal (Rodrigues)
    n = pf.normals[module * 12 + 3]
    a = np.radians(120)
    K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    R = np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K
    used = np.any(p[rows] != 0, axis=1)
    p[rows[used]] = (p[rows[used]] - centre) @ R.T + centre
    report = lint(layout, with_rows(pf, p))
    rotated = [f for f in report.findings if f.check == "orientation"]
    assert len(rotated) == 1 and set(rotated[0].triangles) == {module}
    assert "120" in rotated[0].message


def test_collapsed_mirrored_and_short_taxel2repr(layout):
    pf = demo_positions(layout)
    p = pf.positions.copy()
    collapsed, mirrored = 4, 11
    rows = np.arange(collapsed * 12, collapsed * 12 + 12)
    used = np.any(p[rows] != 0, axis=1)
    p[rows[used]] = p[collapsed * 12 + 3]
    # mirror a module's pattern in its own plane: swap the rows of mirror-symmetric pads
    base = mirrored * 12
    for i, j in ((0, 7), (1, 5), (2, 4), (11, 8)):
        p[[base + i, base + j]] = p[[base + j, base + i]]
    faulty = PositionsFile(pf.name, pf.spatial_sampling, pf.taxel2repr[:150].copy(), p, pf.normals)
    found = checks(lint(layout, faulty))
    assert found["collapsed-module"] == {collapsed}
    assert found["mirror"] == {mirrored}
    assert "taxel2repr-length" in found and {14, 15} <= found["taxel2repr-length"]


def test_taxel2repr_content_and_placeholder_normals(layout):
    pf = demo_positions(layout)
    repr_ = pf.taxel2repr.copy()
    repr_[5 * 12 + 1] = 99
    normals = np.tile([1.0, 0.0, 0.0], (pf.n_rows, 1)) * np.any(pf.positions != 0, axis=1)[:, None]
    faulty = PositionsFile(pf.name, pf.spatial_sampling, repr_, pf.positions, normals)
    found = checks(lint(layout, faulty))
    assert found["taxel2repr-content"] == {5}
    assert "placeholder-normals" in found


def test_duplicate_ids_and_module_sets(layout, tmp_path):
    text = demo_layout_path().read_text()
    path = tmp_path / "dup.ini"
    path.write_text(
        text + "triangle_10pad\t2\t200\t0\t0\t5\t0\ntriangle_10pad\t30\t96\t0\t0\t5\t0\n"
    )
    faulty = read_layout(path)
    found = checks(lint(faulty, demo_positions(layout)))
    assert found["duplicate-id"] == {2}
    assert 30 in found["module-sets-differ"]


def test_all_problems_are_reported_not_the_first(layout):
    pf = demo_positions(layout)
    p = pf.positions.copy()
    p[4 * 12 : (4 + 1) * 12] = np.where(p[4 * 12 : 5 * 12] != 0, p[4 * 12 + 3], 0)
    faulty = PositionsFile(pf.name, pf.spatial_sampling, pf.taxel2repr[:100], p, pf.normals)
    assert len({f.check for f in lint(layout, faulty).findings}) >= 2


def test_positions_model_gets_real_outward_normals(layout, tmp_path):
    pf = demo_positions(layout)
    placeholder = (
        np.tile([1.0, 0.0, 0.0], (pf.n_rows, 1)) * np.any(pf.positions != 0, axis=1)[:, None]
    )
    path = write_positions(
        PositionsFile(pf.name, "taxel", pf.taxel2repr, pf.positions, placeholder),
        tmp_path / "p.txt",
    )
    model = model_from_positions(read_positions(path), layout).taxels()
    # on the demo cylinder (axis y) outward is radial: (x, 0, z) direction
    radial = model.positions * np.array([1.0, 0.0, 1.0])
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.all(np.einsum("ij,ij->i", model.normals, radial) > 0.95)
