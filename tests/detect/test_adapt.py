"""Adapting the network to a capture's own pads (``detect.adapt``): lattice growth on a
constructed lattice, the cutouts, and a drawn look the network never saw."""

import numpy as np
import pytest

from drawn_pads import drawn_skin, hex_lattice, matched
from skincal.detect.adapt import (
    NETWORK_PITCH_PX,
    AdaptFrame,
    adapt_network,
    adaptation_cutouts,
    adapted_detector,
    detect_adapted,
    grown_on_lattice,
)
from skincal.errors import SkincalError


def test_lattice_growth_takes_lattice_points_only():
    pitch = 10.0
    lattice = hex_lattice(pitch, np.array([50.0, 50.0]), 6, 8, 10.0)
    seeds = lattice[:20]
    # off the lattice, even where it would go on past its edge: its triangles' centres
    a, b, c = lattice[:-9], lattice[1:-8], lattice[8:-1]
    off = (a + b + c) / 3
    off = off[np.min(np.linalg.norm(off[:, None] - lattice[None], axis=2), axis=1) > 0.3 * pitch]
    assert len(off) > 10
    grown = grown_on_lattice(seeds, np.r_[lattice[20:], off], pitch, rounds=10)
    on = np.min(np.linalg.norm(grown[:, None] - lattice[None], axis=2), axis=1) < 1e-6
    assert on.all()
    assert len(grown) > 30  # grew well past the seeds


def test_cutouts_have_positives_on_seeds_and_negatives_between():
    image, centres, _ = drawn_skin("lighter", 20.0, seed=2)
    cutouts = adaptation_cutouts([AdaptFrame(image, centres, 20.0)])
    assert cutouts.images.shape[1:] == (16, 16, 3)
    positives = int(cutouts.taxel.sum())
    assert 0 < positives <= 4 * len(centres)
    assert (cutouts.taxel == 0).sum() > positives
    with pytest.raises(SkincalError, match="too few"):
        adaptation_cutouts([AdaptFrame(image, centres[:2], 20.0)])


def test_adapted_network_finds_a_drawn_look_from_half_its_pads():
    pitch = 2 * NETWORK_PITCH_PX  # resampled to the network's pitch on the way
    image, centres, _ = drawn_skin("darker", pitch, seed=5)
    from skincal.detect.detector import TaxelDetector

    base = TaxelDetector.load(use_verifier=False)
    before = base.detect(image).of_kind("taxel").uv
    seeds = AdaptFrame(image, centres[::2], pitch)
    network, _ = adapt_network(base.network, [seeds], epochs=6)
    found = detect_adapted(adapted_detector(network), seeds)
    recall, precision, error = matched(found.uv, centres, pitch)
    assert matched(before, centres, pitch)[0] < 0.5  # a look the shipped network misses
    assert recall >= 0.9 and precision >= 0.95, (recall, precision)
