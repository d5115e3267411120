"""The twin's skin looks: other looks change the image, never the truth; the geometry stage
finds the copper discs of the palm's look at their true centres."""

import numpy as np
import pytest

from skincal.detect.pattern import PadPattern
from skincal.detect.pattern_detector import pattern_detections
from skincal.errors import SkincalError
from skincal.evaluate.detection import evaluate_frame
from skincal.model.module_geometry import TRIANGLE_10PAD
from skincal.synth.parts import load_part
from skincal.synth.skin_looks import SKIN_LOOKS, draw_skin_look, look_rng
from skincal.synth.twin import RenderSettings, Variant, render_capture


@pytest.fixture(scope="module")
def renders():
    part = load_part("demo")
    return {
        look: render_capture(
            part, RenderSettings(1, (640, 480), 5, "lab", Variant(), skin_look=look)
        )
        for look in SKIN_LOOKS
    }


def test_looks_change_the_image_not_the_truth(renders):
    twin_capture, twin_truth, twin_views = renders["twin"]
    skin = twin_views[0].skin_mask
    for look, (capture, truth, _) in renders.items():
        assert truth["skin_look"] == look
        assert truth["taxels"] == twin_truth["taxels"]
        assert truth["frames"][0]["visible"] == twin_truth["frames"][0]["visible"]
        if look != "twin":
            difference = np.abs(
                capture.frames[0].color.astype(int) - twin_capture.frames[0].color.astype(int)
            )
            assert difference[skin].mean() > 5.0, look


def test_looks_are_seeded_and_the_twin_look_draws_nothing():
    assert draw_skin_look("twin", look_rng(0)) is None
    for look in SKIN_LOOKS[1:]:
        a, b = draw_skin_look(look, look_rng(4)), draw_skin_look(look, look_rng(4))
        assert np.allclose(a.board_rgb8, b.board_rgb8) and a.radius_scale == b.radius_scale
        other = draw_skin_look(look, look_rng(5))
        assert not np.allclose(a.board_rgb8, other.board_rgb8)


def test_unknown_look_names_the_option():
    with pytest.raises(SkincalError, match="skin look") as error:
        draw_skin_look("velvet", look_rng(0))
    assert error.value.field == "--skin-look"


def test_geometry_finds_the_copper_discs(renders):
    capture, truth, _ = renders["copper"]
    frame = capture.frames[0]
    pattern = PadPattern(TRIANGLE_10PAD.pitch_m, TRIANGLE_10PAD.taxel_radius_m)
    found = pattern_detections(frame.color, frame.depth, capture.intrinsics.fx, pattern)
    matched, good, matched_any, detections, errors = evaluate_frame(found.uv, truth["frames"][0])
    assert matched / good >= 0.9 and matched_any / detections >= 0.95, (matched, good)
    assert np.median(errors) < 1.0


def test_wide_draws_keep_the_kind_of_pad_and_vary_the_rest():
    for look in SKIN_LOOKS[1:]:
        narrow = draw_skin_look(look, look_rng(7))
        draws = [draw_skin_look(look, look_rng(seed), wide=True) for seed in range(40)]
        assert {d.pads for d in draws} == {narrow.pads}
        radii = np.array([d.radius_scale for d in draws])
        assert radii.min() >= 0.75 and radii.max() <= 1.25 and np.ptp(radii) > 0.3
        boards = np.array([d.board_rgb8 for d in draws])
        # any hue: the boards' colours span most of the cube, on every channel
        assert (np.ptp(boards, axis=0) > 150).all(), look
        assert any(d.stain_cover > 0 for d in draws) and any(d.motion_px > 0 for d in draws)
        again = draw_skin_look(look, look_rng(3), wide=True)
        assert np.allclose(again.board_rgb8, draws[3].board_rgb8)


def test_a_wide_look_changes_the_image_not_the_truth():
    part = load_part("demo")
    narrow = render_capture(
        part, RenderSettings(1, (640, 480), 5, "lab", Variant(), skin_look="dark")
    )
    wide = render_capture(
        part, RenderSettings(1, (640, 480), 5, "lab", Variant(), skin_look="dark", wide_look=True)
    )
    assert wide[1]["taxels"] == narrow[1]["taxels"] and wide[1]["wide_look"]
    assert wide[1]["frames"][0]["visible"] == narrow[1]["frames"][0]["visible"]
    skin = narrow[2][0].skin_mask
    difference = np.abs(wide[0].frames[0].color.astype(int) - narrow[0].frames[0].color.astype(int))
    assert difference[skin].mean() > 5.0


def test_unknown_training_looks_name_the_option():
    from skincal.recipe.cutouts import check_skin_looks

    check_skin_looks(("twin", "gold"))
    for looks in ((), ("twin", "velvet")):
        with pytest.raises(SkincalError) as error:
            check_skin_looks(looks)
        assert error.value.field == "--skin-looks"


def test_a_ring_thinner_than_a_pixel_darkens_the_pixels_it_crosses_by_its_share():
    """A camera pixel integrates over its area: a 0.15 mm ring seen at 0.3 mm per pixel
    darkens the row of pixels across it by the ring's width, wherever the pixels fall;
    sampled at the pixel centres only, half the phases would miss it entirely."""
    from types import SimpleNamespace

    from skincal.synth.render import skin_look_albedo
    from skincal.synth.skin_looks import SkinLook

    ring_m, gain, pixel_m, radius_m = 0.15e-3, 0.35, 0.3e-3, 1.5e-3
    look = SkinLook(
        name="gold",
        board_rgb8=np.full(3, 180.0),
        pads="outlined",
        pad_gain=np.ones(3),
        pad_rgb8=np.zeros(3),
        rim=False,
        traces=False,
        ring_m=ring_m,
        radius_scale=1.0,
        ring_gain=gain,
    )
    pads = np.full((1, 12, 2), 10.0)  # one pad at the origin, the others far away
    pads[0, 0] = 0.0
    scene = SimpleNamespace(
        skin_look=look,
        pad_table=pads,
        radius_table=np.full((1, 12), radius_m),
        thermal_table=np.zeros((1, 12), bool),
        rgb_table=np.full((1, 3), 0.5),
        noise=None,
    )
    exact = ring_m * 0.5 * (1 - gain)  # darkening integrated across the ring, metres
    for phase in np.linspace(0, 1, 17)[:-1]:
        u = (np.arange(12) + phase) * pixel_m + 0.6e-3  # a row of pixels across the ring
        q = np.c_[u, np.zeros_like(u)]
        module = np.zeros(len(u), int)
        albedo, _, _ = skin_look_albedo(scene, q, module, np.full(len(u), pixel_m))
        darkening = (0.5 - albedo[:, 1]) * pixel_m
        assert darkening.sum() == pytest.approx(exact, rel=0.4), phase
        # no pixel is all ring: it is wider than the ring
        assert albedo[:, 1].min() > 0.5 * gain + 1e-6
