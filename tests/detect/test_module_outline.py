"""Module boards found by their outline (``detect.module_outline``): drawn tilings of boards
at known maps recovered, whatever their colours, with the pads invisible; lone triangles and
holes between boards refused; the pads of boards merged with the pads found."""

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from drawn_pads import MODULE_OUTLINE, MODULE_PADS, PATTERN, drawn_tiling
from skincal.detect.module_outline import (
    OutlinedModules,
    board_inset,
    grown_boards,
    outlined_modules,
    pads_with_outlined,
    tiled,
)
from skincal.detect.pattern import PadCandidates, PadPattern
from skincal.detect.pattern_detector import with_outlined_modules

PITCH_PX = 12.0
# the outline's centroid lies 0.026 pitch from the pads' centre (``module_outline._affine``)
CENTRING_PX = 0.026 * PITCH_PX


def _place_errors(boards, places):
    """The median and largest distance (px) from each true place (B, 10, 2) to the nearest
    place the boards put."""
    predicted = boards.placed(MODULE_PADS).reshape(-1, 2)
    distance = cKDTree(predicted).query(places.reshape(-1, 2))[0]
    return float(np.median(distance)), float(distance.max())


@pytest.mark.parametrize("seed", [0, 1, 2, 5])
def test_boards_of_any_colour_place_pads_that_do_not_show(seed):
    image, places, _ = drawn_tiling(PITCH_PX, seed)
    boards = outlined_modules(image, MODULE_OUTLINE, PITCH_PX)
    assert len(boards) == 6
    median, worst = _place_errors(boards, places)
    assert median < CENTRING_PX + 0.1
    assert worst < CENTRING_PX + 0.3


def test_a_board_of_a_frame_larger_and_smaller_is_found():
    # a pitch map a little off the drawn one (depth scale, the skin's thickness): the
    # coarse search lets each edge lie anywhere from 0.7 to 1.25 of its distance
    image, places, _ = drawn_tiling(PITCH_PX, 1)
    for given in (0.9 * PITCH_PX, 1.1 * PITCH_PX):
        boards = outlined_modules(image, MODULE_OUTLINE, given)
        predicted = boards.placed(MODULE_PADS).reshape(-1, 2)
        assert len(boards) == 6
        assert np.median(cKDTree(predicted).query(places.reshape(-1, 2))[0]) < 0.6


def test_a_lone_triangle_is_not_a_board():
    # clutter that happens to have three edges of the size: no board beside it
    image, _, maps = drawn_tiling(PITCH_PX, 2)
    shell = image[5, 5].copy()
    lone = image.copy()
    # everything but the first board painted over with the shell
    keep = np.zeros(image.shape[:2], np.uint8)
    corners = MODULE_OUTLINE @ maps[0, :, :2].T + maps[0, :, 2]
    cv2.fillPoly(keep, [np.round(corners * 1.0).astype(np.int32)], 1)
    keep = cv2.dilate(keep, np.ones((5, 5), np.uint8)) > 0
    lone[~keep] = shell
    assert len(outlined_modules(lone, MODULE_OUTLINE, PITCH_PX)) == 0


def test_nothing_to_find_is_empty():
    rng = np.random.default_rng(0)
    noise = np.clip(rng.normal(128, 6, (200, 220, 3)), 0, 255).astype(np.uint8)
    for found in (
        outlined_modules(noise, MODULE_OUTLINE, PITCH_PX),
        outlined_modules(noise, MODULE_OUTLINE, np.zeros((200, 220))),
        outlined_modules(noise, MODULE_OUTLINE[:2], PITCH_PX),
    ):
        assert len(found) == 0
        assert found.affine.shape == (0, 2, 3)
        assert found.placed(MODULE_PADS).shape == (0, 10, 2)


def test_a_textured_box_gives_no_board():
    # blobs of the pads' size and colour steps of all sizes, as the twin's mottled boxes
    rng = np.random.default_rng(4)
    blobs = cv2.GaussianBlur(rng.normal(0, 1, (240, 260)).astype(np.float32), (0, 0), 3.0)
    texture = np.clip(128 + 60 * blobs[..., None] / blobs.std() * [1.0, 0.8, 0.3], 0, 255)
    assert len(outlined_modules(texture.astype(np.uint8), MODULE_OUTLINE, PITCH_PX)) == 0


def test_the_tiling_is_three_boards_joined_by_neighbours():
    image, _, _ = drawn_tiling(PITCH_PX, 0)
    boards = outlined_modules(image, MODULE_OUTLINE, PITCH_PX)
    assert tiled(boards, MODULE_OUTLINE).all()
    two = boards.select(np.argsort(boards.affine[:, 0, 2])[:2])
    assert not tiled(two, MODULE_OUTLINE).any()


def _boards(image_places_maps):
    _, places, maps = image_places_maps
    return OutlinedModules(maps, np.ones((len(maps), 3)), np.full(len(maps), 20.0)), places


def test_found_pads_on_places_stay_a_stray_inside_goes_missing_places_come():
    boards, places = _boards(drawn_tiling(PITCH_PX, 0))
    true = places.reshape(-1, 2)
    rng = np.random.default_rng(1)
    found = true[::2] + rng.normal(0, 0.2, true[::2].shape)
    # a via between the pads of board 0, and a blob beside the skin
    stray = places[0, :3].mean(axis=0)
    outside = true.max(axis=0) + 5 * PITCH_PX
    uv = np.vstack([found, stray, outside])
    kept, on_place, added, _ = pads_with_outlined(uv, boards, MODULE_OUTLINE, MODULE_PADS)
    assert set(kept) == set(range(len(found))) | {len(found) + 1}
    assert on_place.sum() == len(found)
    everything = np.vstack([uv[kept], added])
    assert len(everything) == len(true) + 1
    assert cKDTree(everything).query(true)[0].max() < 0.8


def test_a_pad_on_the_shell_between_two_boards_goes_a_neighbours_pad_stays():
    boards, places = _boards(drawn_tiling(PITCH_PX, 0))
    centres = places.mean(axis=1)
    # blobs on the strip of shell between boards 0-1, 1-2 and 2-3 (half-way between their
    # centres), and board 5 unseen: its pads, one strip beyond board 4, are found
    gaps = (centres[:3] + centres[1:4]) / 2
    seen = boards.select(np.arange(5))
    uv = np.vstack([places[:5].reshape(-1, 2), places[5], gaps])
    kept, _, _, _ = pads_with_outlined(uv, seen, MODULE_OUTLINE, MODULE_PADS)
    assert set(kept) == set(range(60))


def test_a_board_whose_places_miss_its_pads_is_dropped():
    boards, places = _boards(drawn_tiling(PITCH_PX, 0))
    # the first board's outline a third of a pitch off the pads found on it
    moved = boards.affine.copy()
    moved[0, :, 2] += [0.33 * PITCH_PX, 0.0]
    off = OutlinedModules(moved, boards.step, boards.snr)
    found = places[0, :4]
    kept, _, added, _ = pads_with_outlined(found, off, MODULE_OUTLINE, MODULE_PADS)
    assert len(kept) == 4
    assert cKDTree(added).query(places[0])[0].min() > 0.3 * PITCH_PX


def test_the_boards_inset_is_measured_from_the_pads_on_them():
    boards, places = _boards(drawn_tiling(PITCH_PX, 3))
    # boards drawn 6 % inside their outline, the pads where they are
    shrunk = boards.affine.copy()
    shrunk[:, :, :2] *= 0.94
    seen = OutlinedModules(shrunk, boards.step, boards.snr)
    inset = board_inset(seen, MODULE_PADS, places.reshape(-1, 2), None)
    assert inset == pytest.approx(0.06, abs=0.005)
    # without pads, from the pitch the depth gives
    pitch_map = np.full((420, 460), PITCH_PX)
    assert board_inset(seen, MODULE_PADS, np.zeros((0, 2)), pitch_map) == pytest.approx(
        0.06, abs=0.01
    )


def test_geometry_with_outlines_finds_the_pads_of_gold_like_boards():
    # outlined pads too faint to see: the boards place them
    image, places, _ = drawn_tiling(PITCH_PX, 5)
    pattern = PadPattern(
        PATTERN.pitch_m, PATTERN.radius_m, MODULE_PADS, module_outline=MODULE_OUTLINE
    )
    found = with_outlined_modules(image, PadCandidates.empty(), pattern, PITCH_PX)
    assert len(found) == 60
    distance = cKDTree(found.uv).query(places.reshape(-1, 2))[0]
    assert distance.max() < CENTRING_PX + 0.3


def test_in_a_photo_boards_that_hold_no_pads_found_leave_the_pads_alone():
    # without depth a board must hold pads found; boards that hold none are dropped before
    # they could take the pads found elsewhere for clutter
    image, places, _ = drawn_tiling(PITCH_PX, 5)
    pattern = PadPattern(
        PATTERN.pitch_m, PATTERN.radius_m, MODULE_PADS, module_outline=MODULE_OUTLINE
    )
    elsewhere = places.reshape(-1, 2)[:20] + [0.0, 30 * PITCH_PX]
    found = PadCandidates(
        elsewhere, np.ones(20), np.ones(20), np.full(20, 3), PITCH_PX * 0.34, PITCH_PX
    )
    kept = with_outlined_modules(image, found, pattern, PITCH_PX)
    assert np.array_equal(kept.uv, elsewhere)
    # with depth (a map of the pitch) the boards are trusted, and the far group dropped
    with_depth = with_outlined_modules(image, found, pattern, np.full(image.shape[:2], PITCH_PX))
    assert len(with_depth) == 60


@pytest.mark.parametrize("squash", [1.0, 0.55])
def test_boards_grow_from_one_along_the_tiling_even_seen_obliquely(squash):
    # seen at 57 degrees the edges lie beyond the coarse search's range of distances; a
    # board's neighbour, turned half round about their common edge, is found from it
    image, places, maps = drawn_tiling(PITCH_PX, 3, squash=squash)
    # the first board, from the truth, its colour step measured outside less inside
    centre = maps[0][:, 2]
    corner = maps[0] @ np.r_[MODULE_OUTLINE[0] * 1.15, 1.0]
    step = image[int(corner[1]), int(corner[0])].astype(float) - image[
        int(centre[1]), int(centre[0])
    ].astype(float)
    seed = OutlinedModules(maps[:1].copy(), step[None], np.array([20.0]))
    grown = grown_boards(image, seed, MODULE_OUTLINE, PITCH_PX)
    assert len(grown) == 6
    median, worst = _place_errors(grown, places)
    assert median < CENTRING_PX + 0.15
    assert worst < CENTRING_PX + 0.5


def test_boards_grow_into_nothing_on_a_plain_shell():
    image, places, maps = drawn_tiling(PITCH_PX, 3)
    plain = np.empty_like(image)
    plain[:] = image[2, 2]
    seed = OutlinedModules(maps[:1].copy(), np.array([[30.0, 30.0, 30.0]]), np.array([20.0]))
    assert len(grown_boards(plain, seed, MODULE_OUTLINE, PITCH_PX)) == 1
