"""The scale the networks read: frames outside the pitch they learnt are resampled to it."""

import numpy as np
import pytest

from skincal.detect.scale import (
    NETWORK_PITCH_PX,
    TRAINED_PITCH_PX,
    from_resampled,
    network_scale,
    resampled,
    resampled_depth,
    to_resampled,
)


def test_frames_inside_the_trained_pitches_are_read_as_they_are():
    low, high = TRAINED_PITCH_PX
    for pitch in (low, NETWORK_PITCH_PX, high, None, float("nan"), 0.0, -3.0):
        assert network_scale(pitch) == 1.0
    assert network_scale(3 * NETWORK_PITCH_PX) == pytest.approx(1 / 3)
    assert network_scale(NETWORK_PITCH_PX / 2) == pytest.approx(2.0)


def test_a_disc_resampled_lands_where_the_coordinates_say():
    import cv2

    image = np.zeros((90, 120, 3), np.uint8)
    cv2.circle(image, (61, 37), 9, (255, 255, 255), -1)
    for scale in (0.4, 2.5):
        small = resampled(image, scale)
        gray = small[:, :, 0].astype(float)
        ys, xs = np.mgrid[: gray.shape[0], : gray.shape[1]]
        centre = np.array([(gray * xs).sum(), (gray * ys).sum()]) / gray.sum()
        assert np.allclose(centre, to_resampled(np.array([61.0, 37.0]), scale), atol=0.3)
        assert np.allclose(from_resampled(centre, scale), [61, 37], atol=0.3 / scale)


def test_depth_is_resampled_without_mixing_skin_and_background():
    depth = np.zeros((40, 60), np.float32)
    depth[10:30, 20:40] = 0.4
    depth[:, 50:] = 2.0
    small = resampled_depth(depth, (16, 24))
    assert small.shape == (16, 24)
    assert set(np.unique(small).tolist()) <= set(np.unique(depth).tolist())


def test_the_shipped_network_finds_the_twins_pads_in_a_close_up():
    """A twin frame enlarged 2.5 times (a pitch of about 40 px, as a camera 2.5 times closer
    sees it) is resampled to the network's pitch from its depth: the pads are found where
    the truth, enlarged, puts them; read as it is, the network misses a third of them."""
    import cv2

    from skincal.detect.detector import TaxelDetector
    from skincal.evaluate.detection import evaluate_frame
    from skincal.synth.parts import load_part
    from skincal.synth.twin import RenderSettings, render_capture

    capture, truth, _ = render_capture(
        load_part("demo"), RenderSettings(1, (1280, 720), seed=9001, style="mixed")
    )
    frame, seen = capture.frames[0], truth["frames"][0]
    # at the twin's own scale nothing is resampled, with a colour gate or without one (an
    # adapted network's), where a grey wall 2.5 m behind the part, most of the frame, must
    # not pass for the skin
    sides = ((0, 0), (960, 960))
    wall_color = np.pad(frame.color, (*sides, (0, 0)), constant_values=128)
    wall_depth = np.pad(frame.depth, sides, constant_values=2.5)
    assert (wall_depth == 2.5).mean() > 0.5
    from skincal.detect.adapt import adapted_detector

    shipped = TaxelDetector.load(use_verifier=False)
    gateless = adapted_detector(shipped.network, pad_pitch_m=shipped.pad_pitch_m)
    # enough found that the two answers agreeing says something: of the 120 visible pads the
    # shipped detector finds 117, the network without its gate (not adapted) 49
    for detector, least in ((TaxelDetector.load(), 100), (gateless, 40)):
        as_is = detector.detect(wall_color, wall_depth, capture.intrinsics.fx, rescale=False)
        found = detector.detect(wall_color, wall_depth, capture.intrinsics.fx)
        assert len(found) > least and np.array_equal(found.uv, as_is.uv)
    uv = np.array([[t["u"], t["v"]] for t in seen["visible"]])
    x0, y0 = np.maximum(np.floor(np.median(uv, axis=0)).astype(int) - [160, 120], 0)
    crop = (slice(y0, y0 + 240), slice(x0, x0 + 320))
    scale = 2.5
    color = cv2.resize(frame.color[crop], None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
    depth = resampled_depth(frame.depth[crop], color.shape[:2])
    inside = [
        dict(t, u=(t["u"] - x0 + 0.5) * scale - 0.5, v=(t["v"] - y0 + 0.5) * scale - 0.5)
        for t in seen["visible"]
        if x0 + 8 <= t["u"] < x0 + 312 and y0 + 8 <= t["v"] < y0 + 232
    ]
    assert len(inside) > 30
    close_up = {"visible": inside}
    detector = TaxelDetector.load()
    fx = capture.intrinsics.fx * scale
    found = detector.detect(color, depth, fx).of_kind("taxel")
    hits, good, right, n_found, errors = evaluate_frame(found.uv, close_up)
    assert hits / good > 0.85 and right / max(n_found, 1) > 0.9
    assert np.median(errors) < 0.8 * scale
    as_seen = detector.detect(color, depth, fx, rescale=False).of_kind("taxel")
    seen_hits, _, seen_right, seen_found, _ = evaluate_frame(as_seen.uv, close_up)
    assert seen_hits < 0.75 * hits and seen_right / max(seen_found, 1) < right / n_found


def test_the_any_look_network_reads_drawn_pads_of_any_colour_at_any_scale():
    """Pads drawn lighter, darker or outlined on a board of a random hue, at the networks'
    pitch and at 40 px: the any-look weights find them where the default (green) ones do
    not, given the pitch (``--pad-px``)."""
    from drawn_pads import drawn_skin, matched
    from skincal.detect.detector import TaxelDetector

    any_look = TaxelDetector.load("any-look")
    default = TaxelDetector.load()
    recalls, precisions, default_recalls = [], [], []
    for look in ("lighter", "darker", "outlined"):
        for pitch, shape in ((15.0, (300, 320)), (40.0, (700, 760))):
            image, centres, _ = drawn_skin(look, pitch, seed=11, shape=shape)
            found = any_look.detect(image, pitch_px=pitch).of_kind("taxel").uv
            recall, precision, _ = matched(found, centres, pitch)
            recalls.append(recall)
            precisions.append(precision)
            theirs = default.detect(image, pitch_px=pitch).of_kind("taxel").uv
            default_recalls.append(matched(theirs, centres, pitch)[0])
    assert min(recalls) > 0.8 and np.mean(precisions) > 0.5
    assert np.mean(default_recalls) < 0.5


def test_shipped_weights_by_name():
    from skincal.detect.detector import (
        SHIPPED_WEIGHTS,
        TaxelDetector,
        default_weights_path,
        shipped_weights_path,
        weights_path,
    )
    from skincal.errors import SkincalError

    assert weights_path(None) == default_weights_path() == shipped_weights_path("default")
    for name in SHIPPED_WEIGHTS:
        assert weights_path(name).is_file() and weights_path(name).stat().st_size < 1_000_000
    any_look = TaxelDetector.load("any-look")
    # no colour assumed: only the depth (where there is one) confines the dense pass
    assert (any_look.gate.low, any_look.gate.high) == ((0, 0, 0), (255, 255, 255))
    with pytest.raises(SkincalError, match="no shipped weights called 'green'"):
        shipped_weights_path("green")


def test_the_pitch_in_pixels_is_the_skins_own_pitch_seen_at_its_depth():
    """The depth gives the pitch in pixels from the skin's pad pitch, which the caller (the
    part's pattern) or the weights file (the skin the networks learnt) gives; with neither,
    the pitch is unknown and nothing is resampled."""
    from skincal.detect.detector import DetectorSettings, TaxelDetector
    from skincal.detect.networks import build_network
    from skincal.model.module_geometry import TRIANGLE_10PAD

    depth = np.full((60, 80), 0.4, np.float32)
    mask = np.ones(depth.shape, bool)
    shipped = TaxelDetector.load()
    assert shipped.pad_pitch_m == pytest.approx(TRIANGLE_10PAD.pitch_m)
    assert shipped.skin_pitch_px(depth, 900.0, mask) == pytest.approx(
        900.0 * TRIANGLE_10PAD.pitch_m / 0.4
    )
    wider = TaxelDetector.load(pad_pitch_m=2 * TRIANGLE_10PAD.pitch_m)
    assert wider.skin_pitch_px(depth, 900.0, mask) == pytest.approx(
        2 * shipped.skin_pitch_px(depth, 900.0, mask)
    )
    unknown = TaxelDetector(build_network("cnn2"), settings=DetectorSettings(gate=None))
    assert unknown.skin_pitch_px(depth, 900.0, mask) is None
