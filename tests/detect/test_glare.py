"""Pads clipped by glare: white discs drawn at known pixels on pale soldermask are found there,
bright strips and lone highlights are not, and the detector adds them on a twin glare frame."""

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from skincal.detect.glare import PAD_RADIUS_PITCHES, clipped_pads, roundness
from skincal.evaluate.detection import match

PITCH = 16.0
SUBSTRATE = (215, 205, 190)  # soldermask washed pale by a highlight, not yet clipped
UPSAMPLE = 8


def lattice(rows: int, columns: int, origin=(40.3, 40.7)) -> np.ndarray:
    """(rows * columns, 2) centres of a triangular lattice of pitch ``PITCH``, pixels."""
    points = [
        (origin[0] + PITCH * (c + 0.5 * (r % 2)), origin[1] + PITCH * np.sqrt(3) / 2 * r)
        for r in range(rows)
        for c in range(columns)
    ]
    return np.array(points)


def draw(
    shape, discs=(), strip=None, seed=0, noise=2.0, substrate=SUBSTRATE, disc=(255, 255, 255)
) -> np.ndarray:
    """(H, W, 3) uint8: ``substrate`` with discs of a pad's radius and colour ``disc`` at
    ``discs`` (sub-pixel centres, drawn 8x and shrunk) and optionally a strip of that colour
    ``(y, width)``, plus Gaussian noise of ``noise`` DN after the clipping."""
    h, w = shape
    big = np.zeros((h * UPSAMPLE, w * UPSAMPLE), np.uint8)
    radius = PAD_RADIUS_PITCHES * PITCH * UPSAMPLE
    for u, v in discs:
        # pixel centres at integers: the 8x pixel (8u + 3.5, 8v + 3.5) is pixel (u, v)
        centre = (
            int(round((u + 0.4375) * UPSAMPLE * 16)),
            int(round((v + 0.4375) * UPSAMPLE * 16)),
        )
        cv2.circle(big, centre, int(round(radius * 16)), 255, -1, cv2.LINE_AA, shift=4)
    if strip is not None:
        y, width = strip
        big[int((y - width / 2) * UPSAMPLE) : int((y + width / 2) * UPSAMPLE)] = 255
    cover = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA).astype(float) / 255
    image = np.array(substrate, float) * (1 - cover[..., None])
    image += np.array(disc, float) * cover[..., None]
    image += np.random.default_rng(seed).normal(0, noise, image.shape)
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def ring_and_inner(rows=5, columns=6):
    """A lattice's border pads (what the network found) and its inner pads (clipped)."""
    points = lattice(rows, columns)
    inner = np.array(
        [
            p
            for i, p in enumerate(points)
            if 0 < i // columns < rows - 1 and 0 < i % columns < columns - 1
        ]
    )
    ring = np.array([p for p in points if not any(np.allclose(p, q) for q in inner)])
    return ring, inner


# green clipped, red and blue not: pale green discs brighter than the soldermask
COLOURED = {"substrate": (110, 250, 100), "disc": (175, 255, 170)}


def test_clipped_pads_are_found_at_the_drawn_centres():
    ring, inner = ring_and_inner()
    image = draw((150, 180), inner)
    # the ring is what the network found; the clipped inner pads are left to glare.py
    uv, contrast = clipped_pads(image, ring, ring, PITCH)
    pairs = match(uv, inner, 1.0)
    assert len(uv) == len(inner) == len(pairs)
    assert np.max(pairs[:, 2]) < 0.35 and np.all(contrast >= 20)


def test_pads_already_detected_are_not_found_again():
    points = lattice(4, 5)
    image = draw((140, 160), points)
    uv, _ = clipped_pads(image, points, points, PITCH)
    assert uv.shape == (0, 2)


def test_a_bright_strip_between_modules_is_not_a_pad():
    points = lattice(5, 6)
    strip_y = points[:, 1].min() + PITCH * np.sqrt(3)  # along the third row, a pad wide
    image = draw((150, 180), (), strip=(strip_y, 2 * PAD_RADIUS_PITCHES * PITCH))
    uv, _ = clipped_pads(image, points, points, PITCH)
    assert uv.shape == (0, 2)


def test_a_lone_highlight_is_not_a_pad():
    image = draw((120, 120), [(60.2, 60.6)])
    uv, contrast = clipped_pads(image, np.zeros((0, 2)), np.array([[5.0, 5.0]]), PITCH)
    assert uv.shape == (0, 2) and contrast.shape == (0,)


def test_nothing_saturated_or_no_taxels_gives_empty_arrays():
    pale = np.full((80, 80, 3), 200, np.uint8)
    uv, contrast = clipped_pads(pale, np.zeros((0, 2)), np.array([[40.0, 40.0]]), PITCH)
    assert uv.shape == (0, 2) and contrast.shape == (0,)
    points = lattice(4, 5)
    uv, _ = clipped_pads(draw((140, 160), points), np.zeros((0, 2)), np.zeros((0, 2)), PITCH)
    assert uv.shape == (0, 2)
    with pytest.raises(ValueError, match="pitch_px"):
        clipped_pads(pale, np.zeros((0, 2)), np.zeros((0, 2)), 0.0)


def test_roundness_of_a_disc_an_ellipse_and_a_ridge():
    yy, xx = np.mgrid[-30:31, -30:31].astype(np.float32)
    sigma = 4.0
    disc = np.exp(-(xx**2 + yy**2) / (2 * sigma**2))
    ellipse = np.exp(-(xx**2 + (2 * yy) ** 2) / (2 * sigma**2))  # axes 1 : 0.5
    ridge = np.exp(-(yy**2) / (2 * sigma**2))
    centre = np.array([[30, 30]])
    assert roundness(disc, centre)[0] == pytest.approx(1.0, abs=0.02)
    assert 0.15 < roundness(ellipse, centre)[0] < 0.5  # curvature ratio 1 : 4
    assert roundness(ridge, centre)[0] == pytest.approx(0.0, abs=1e-6)


def test_detector_adds_true_taxels_on_a_twin_glare_frame():
    from skincal.detect.detector import TaxelDetector
    from skincal.synth.parts import load_part
    from skincal.synth.twin import RenderSettings, Variant, render_capture

    # a torso frame in the held-out `glare` look, where the network misses some clipped pads
    capture, truth, _ = render_capture(
        load_part("torso"), RenderSettings(1, (1280, 720), 11, "glare", Variant())
    )
    frame, seen = capture.frames[0], truth["frames"][0]
    fx = capture.intrinsics.fx
    with_pads = TaxelDetector.load().detect(frame.color, frame.depth, fx).of_kind("taxel")
    without = TaxelDetector.load(clipped_pads=False).detect(frame.color, frame.depth, fx)
    without = without.of_kind("taxel")
    added = np.array([p for p in with_pads.uv if not np.any(np.all(without.uv == p, axis=1))])
    visible = np.array([[t["u"], t["v"]] for t in seen["visible"]])
    assert len(added) >= 3
    assert len(match(added, visible)) >= 0.8 * len(added)


def test_clipped_pads_are_found_where_the_sensor_clips_under_255(monkeypatch):
    from skincal.detect import glare

    ring, inner = ring_and_inner()
    # white read as 249 +- noise: JPEG and processing after the clipping leave it under 255
    image = draw((150, 180), inner, disc=(249, 249, 249))
    uv, _ = clipped_pads(image, ring, ring, PITCH)
    assert len(match(uv, inner, 1.0)) == len(uv) == len(inner)
    # counting only pixels at 254 or more as saturated, none would be found
    monkeypatch.setattr(glare, "SATURATED_DN", 254)
    assert clipped_pads(image, ring, ring, PITCH)[0].shape == (0, 2)


def test_a_disc_that_shows_its_colour_is_the_networks_to_judge(monkeypatch):
    from skincal.detect import glare

    ring, inner = ring_and_inner()
    image = draw((150, 180), inner, **COLOURED)
    uv, _ = clipped_pads(image, ring, ring, PITCH)
    assert uv.shape == (0, 2)
    monkeypatch.setattr(glare, "MIN_CORE_LEAST_DN", 0.0)
    assert len(match(clipped_pads(image, ring, ring, PITCH)[0], inner, 1.0)) == len(inner)


def test_clipped_discs_with_no_detection_near_are_not_pads(monkeypatch):
    from skincal.detect import glare

    _, inner = ring_and_inner()
    image = draw((150, 180), inner)
    far = np.array([[170.0, 140.0], [170.0, 10.0], [10.0, 140.0]])  # 3+ pitches from all
    uv, _ = clipped_pads(image, far, far, PITCH)
    assert uv.shape == (0, 2)
    # with the anchor anywhere, those with 3 clipped discs around them are found
    around = cKDTree(inner).query_ball_point(inner, 1.5 * PITCH, return_length=True) - 1
    monkeypatch.setattr(glare, "ANCHOR_PITCHES", 20.0)
    uv, _ = clipped_pads(image, far, far, PITCH)
    assert len(match(uv, inner[around >= 3], 1.0)) == len(uv) == (around >= 3).sum() > 0


def test_a_detection_off_a_clipped_pad_is_centred_on_it(monkeypatch):
    from skincal.detect import glare
    from skincal.detect.glare import centre_on_clipped

    ring, inner = ring_and_inner()
    image = draw((150, 180), inner)
    truth = inner[3]
    off = truth + [3.0, -2.0]  # 3.6 px off, as the network leaves it on a clipped pad
    moved = centre_on_clipped(image, np.array([off]), PITCH)
    assert np.linalg.norm(moved[0] - truth) < 1.5  # one step, within the match radius
    # a pad that still shows its colour keeps the network's centre
    green = draw((150, 180), inner, **COLOURED)
    np.testing.assert_array_equal(centre_on_clipped(green, np.array([off]), PITCH), [off])
    # and no detection moves farther than the cap: with a cap of 0.1 pitches, the 3.6 px
    # move stops at 1.6 px
    monkeypatch.setattr(glare, "CENTRE_MAX_PITCHES", 0.1)
    step = centre_on_clipped(image, np.array([off]), PITCH)[0] - off
    assert np.linalg.norm(step) == pytest.approx(0.1 * PITCH)
    assert centre_on_clipped(image, np.zeros((0, 2)), PITCH).shape == (0, 2)
