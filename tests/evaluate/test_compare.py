"""Comparison metrics on constructions with known answers."""

import numpy as np

from skincal.evaluate.compare import HALF_PITCH_M, compare


def lattice(n=60, seed=0):
    rng = np.random.default_rng(seed)
    return np.arange(n), rng.uniform(-0.05, 0.05, size=(n, 3))


def test_a_known_shift_is_absolute_error_not_shape_error():
    ids, p = lattice()
    c = compare(ids, p + [0.001, 0.0, 0.0], ids, p)
    assert np.allclose(c.error_m, 0.001)
    assert c.shape_error_m.max() < 1e-9
    assert c.coverage == 1.0 and not c.wrong_id.any()


def test_swapped_ids_are_wrong_ids_and_missing_ones_lower_coverage():
    ids, p = lattice()
    far = np.argsort(np.linalg.norm(p - p[0], axis=1))[-1]
    swapped = ids.copy()
    swapped[0], swapped[far] = swapped[far], swapped[0]
    c = compare(swapped[:-6], p[:-6], ids, p)
    assert c.wrong_id.sum() == 2 and set(c.taxel_ids[c.wrong_id]) == {0, ids[far]}
    assert np.isclose(c.coverage, 54 / 60) and len(c.missing) == 6
    summary = c.summary()
    assert summary["wrong_ids"] == 2 and summary["missing"] == 6
    assert HALF_PITCH_M > 3e-3


def test_nothing_in_common():
    ids, p = lattice()
    c = compare(ids + 1000, p, ids, p)
    assert c.coverage == 0.0 and c.summary()["absolute"]["mean_mm"] is None
