"""Adapting the network to a capture's own pads (``detect.adapt``): the cutouts, and a drawn
look the shipped network misses, found from half its pads."""

import pytest

from drawn_pads import PATTERN, drawn_skin, matched
from skincal.detect.adapt import (
    NETWORK_PITCH_PX,
    AdaptFrame,
    adapt_network,
    adaptation_cutouts,
    adapted_detector,
    detect_adapted,
)
from skincal.errors import SkincalError


def test_cutouts_have_positives_on_seeds_and_negatives_between():
    image, centres, _ = drawn_skin("lighter", 20.0, seed=2)
    cutouts = adaptation_cutouts([AdaptFrame(image, centres, 20.0, 20.0 * PATTERN.radius_pitches)])
    assert cutouts.images.shape[1:] == (16, 16, 3)
    positives = int(cutouts.taxel.sum())
    assert 0 < positives <= 4 * len(centres)
    assert (cutouts.taxel == 0).sum() > positives
    with pytest.raises(SkincalError, match="too few"):
        adaptation_cutouts([AdaptFrame(image, centres[:2], 20.0, 7.0)])


def test_adapted_network_finds_a_drawn_look_from_half_its_pads():
    pitch = 2 * NETWORK_PITCH_PX  # resampled to the network's pitch on the way
    image, centres, _ = drawn_skin("darker", pitch, seed=5)
    from skincal.detect.detector import TaxelDetector

    base = TaxelDetector.load(use_verifier=False)
    before = base.detect(image).of_kind("taxel").uv
    seeds = AdaptFrame(image, centres[::2], pitch, pitch * PATTERN.radius_pitches)
    network, _ = adapt_network(base.network, [seeds], epochs=6)
    found = detect_adapted(adapted_detector(network), seeds)
    recall, precision, error = matched(found.uv, centres, pitch)
    assert matched(before, centres, pitch)[0] < 0.5  # a look the shipped network misses
    assert recall >= 0.9 and precision >= 0.95, (recall, precision)
    # where the network finds a seed's pad again, the seed's own centre stands
    from scipy.spatial import cKDTree

    assert (cKDTree(found.uv).query(seeds.seed_uv)[0] < 1e-9).all()
