"""``geometry.records.FramedRecord``: rows move between frames only from the frame they are
in, directions turn without moving, and records of different frames never join."""

import numpy as np
import pytest

from skincal.geometry.records import FrameMismatchError
from skincal.recon.fuse import FusedTaxels
from skincal.recon.lift import LiftedTaxels


def _lifted(frame, n, offset=0.0):
    rng = np.random.default_rng(n)
    normals = rng.normal(size=(n, 3))
    return LiftedTaxels(
        frame,
        rng.normal(size=(n, 3)) + offset,
        normals / np.linalg.norm(normals, axis=1, keepdims=True),
        rng.normal(size=(n, 2)),
        np.array(["taxel"] * n),
        np.ones(n),
        np.full(n, 1e-4),
        np.zeros(n, int),
        np.full(n, 30),
    )


def _turn(angle, shift):
    T = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = shift
    return T


def test_transformed_moves_points_turns_normals_and_checks_the_source():
    record = _lifted("cam0", 5)
    T_ref_cam0 = _turn(0.3, [0.1, -0.2, 0.5])
    moved = record.transformed(T_ref_cam0, "cam0", "ref")
    assert moved.frame == "ref" and record.frame == "cam0"
    expected = record.points @ T_ref_cam0[:3, :3].T + T_ref_cam0[:3, 3]
    np.testing.assert_allclose(moved.points, expected)
    np.testing.assert_allclose(moved.normals, record.normals @ T_ref_cam0[:3, :3].T)
    np.testing.assert_array_equal(moved.uv, record.uv)  # pixels ride along
    # and back: the inverse transform from 'ref' gives the record again
    back = moved.transformed(np.linalg.inv(T_ref_cam0), "ref", "cam0")
    np.testing.assert_allclose(back.points, record.points, atol=1e-12)
    with pytest.raises(FrameMismatchError, match="'cam0'.*'cam1'"):
        record.transformed(T_ref_cam0, "cam1", "ref")


def test_select_and_concatenate_keep_one_frame():
    a, b = _lifted("ref", 4), _lifted("ref", 3, offset=10.0)
    both = LiftedTaxels.concatenate([a, b], "ref")
    assert len(both) == 7 and both.frame == "ref"
    np.testing.assert_array_equal(both.points[4:], b.points)
    picked = both.select(np.array([0, 5]))
    np.testing.assert_array_equal(picked.points, both.points[[0, 5]])
    assert picked.frame == "ref" and len(picked.support) == 2
    assert len(LiftedTaxels.concatenate([], "ref")) == 0
    with pytest.raises(FrameMismatchError, match="cam1"):
        LiftedTaxels.concatenate([a, _lifted("cam1", 2)], "ref")


def test_columns_that_are_not_rows_are_kept_whole():
    fused = FusedTaxels.empty("ref")
    assert len(fused) == 0 and fused.frame == "ref"
    full = FusedTaxels(
        "ref",
        np.zeros((3, 3)),
        np.tile([0.0, 0.0, 1.0], (3, 1)),
        np.array(["taxel"] * 3),
        np.ones(3, int),
        np.zeros(3),
        np.zeros(3),
        np.ones(3),
        np.array([0, 1, 2, -1, 1]),  # one entry per input observation
    )
    picked = full.select(np.array([True, False, True]))
    assert len(picked) == 2 and len(picked.observation_index) == 5
