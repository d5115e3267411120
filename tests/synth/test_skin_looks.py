"""The twin's skin looks: other looks change the image, never the truth; the geometry stage
finds the copper discs of the palm's look at their true centres."""

import numpy as np
import pytest

from skincal.errors import SkincalError
from skincal.evaluate.detection import evaluate_frame
from skincal.pipeline.detect_jobs import pad_pattern_of, pattern_detections
from skincal.synth.parts import load_part
from skincal.synth.skin_looks import SKIN_LOOKS, draw_skin_look, look_rng
from skincal.synth.twin import Variant, render_capture


@pytest.fixture(scope="module")
def renders():
    part = load_part("demo")
    return {
        look: render_capture(part, 1, (640, 480), 5, "lab", Variant(), skin_look=look)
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
    found = pattern_detections(frame.color, frame.depth, capture.intrinsics.fx, pad_pattern_of())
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
    narrow = render_capture(part, 1, (640, 480), 5, "lab", Variant(), skin_look="dark")
    wide = render_capture(
        part, 1, (640, 480), 5, "lab", Variant(), skin_look="dark", wide_look=True
    )
    assert wide[1]["taxels"] == narrow[1]["taxels"] and wide[1]["wide_look"]
    assert wide[1]["frames"][0]["visible"] == narrow[1]["frames"][0]["visible"]
    skin = narrow[2][0].skin_mask
    difference = np.abs(wide[0].frames[0].color.astype(int) - narrow[0].frames[0].color.astype(int))
    assert difference[skin].mean() > 5.0


def test_unknown_training_looks_name_the_option():
    from skincal.pipeline.detect_jobs import check_skin_looks

    check_skin_looks(("twin", "gold"))
    for looks in ((), ("twin", "velvet")):
        with pytest.raises(SkincalError) as error:
            check_skin_looks(looks)
        assert error.value.field == "--skin-looks"
