"""Same-kind nearest neighbours on a construction with known pairs."""

import numpy as np

from skincal.geometry.pairs import SameKindIndex


def test_pairs_only_within_kind_and_radius():
    points = np.array([[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0]], float)
    index = SameKindIndex(points, np.array(["taxel", "thermal", "taxel"]))
    query = np.array([[0.0005, 0, 0], [0.0105, 0, 0], [0.0105, 0, 0], [0.05, 0, 0]])
    rows, distance = index.query(query, np.array(["taxel", "taxel", "thermal", "taxel"]), 0.002)
    # the second query is near the thermal pad but is a taxel: no pair
    assert rows.tolist() == [0, -1, 1, -1]
    assert np.allclose(distance[[0, 2]], 0.0005) and np.isinf(distance[[1, 3]]).all()


def test_an_empty_index_pairs_nothing():
    rows, distance = SameKindIndex(np.zeros((0, 3)), np.zeros(0, str)).query(
        np.zeros((2, 3)), np.array(["taxel", "taxel"]), 1.0
    )
    assert rows.tolist() == [-1, -1] and np.isinf(distance).all()
