"""Fusing observations of known pads seen by several views."""

import numpy as np

from skincal.recon.fuse import fuse_taxels
from skincal.recon.lift import LiftedTaxels


def observations(points, kinds, views, noise, rng):
    n = len(points)
    return LiftedTaxels(
        "ref",
        points + rng.normal(scale=noise, size=points.shape),
        np.tile([0.0, 0.0, 1.0], (n, 1)),
        np.zeros((n, 2)),
        np.asarray(kinds),
        np.ones(n),
        np.full(n, noise),
        np.asarray(views),
        np.full(n, 50),
    )


def test_each_pad_seen_by_three_views_fuses_to_one():
    rng = np.random.default_rng(2)
    # a lattice of pads 6.5 mm apart, each seen in 3 views with 0.3 mm noise
    grid = np.stack(np.meshgrid(np.arange(6), np.arange(5)), -1).reshape(-1, 2) * 6.5e-3
    pads = np.c_[grid, np.zeros(len(grid))]
    kinds = np.where(np.arange(len(pads)) % 7 == 0, "thermal", "taxel")
    parts = [observations(pads, kinds, np.full(len(pads), v), 0.3e-3, rng) for v in range(3)]
    fused = fuse_taxels(LiftedTaxels.concatenate(parts, "ref"))
    assert len(fused) == len(pads)
    assert (fused.n_views == 3).all()
    nearest = np.linalg.norm(fused.points[:, None] - pads[None], axis=-1).min(axis=1)
    assert nearest.max() < 0.6e-3
    assert np.isfinite(fused.std_m).all() and (fused.std_m < 1e-3).all()
    assert sorted(fused.kind.tolist()) == sorted(kinds.tolist())


def test_two_pads_of_one_view_never_merge():
    rng = np.random.default_rng(3)
    close = np.array([[0.0, 0.0, 0.0], [1.5e-3, 0.0, 0.0]])
    fused = fuse_taxels(observations(close, ["taxel", "taxel"], [0, 0], 1e-5, rng))
    assert len(fused) == 2 and (fused.n_views == 1).all() and np.isnan(fused.std_m).all()


def test_nothing_to_fuse_is_empty():
    fused = fuse_taxels(LiftedTaxels.empty("ref"))
    assert len(fused) == 0 and fused.points.shape == (0, 3)
