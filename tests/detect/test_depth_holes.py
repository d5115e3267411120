"""The skin's depth (``detect.filters``): holes filled (a shiny board that the depth camera
misses becomes skin at the depth around it; the room and a gap at the skin's edge stay
out), and its surfaces (a ball at the skin's depth is one of its own; pads on a surface
that holds no module the pads fill are dropped; a box beside the skin whose blobs outnumber
its pads does not hide it)."""

import cv2
import numpy as np
from scipy.spatial import cKDTree

from drawn_pads import MODULE_OUTLINE, MODULE_PADS, PATTERN, drawn_tiling, hex_lattice, matched
from skincal.detect.filters import depth_gate, depth_ranges, skin_holes_filled, skin_surfaces
from skincal.detect.module_fit import module_support
from skincal.detect.pattern import PadPattern
from skincal.detect.pattern_detector import on_skin_surfaces, pattern_detections


def _scene():
    # a tilted plane of skin 0.38-0.42 m across the middle, the room at 1.5 m around it
    h, w = 200, 300
    depth = np.full((h, w), 1.5, np.float32)
    rows, cols = np.mgrid[0:h, 0:w]
    plane = 0.38 + 0.04 * cols / w
    on_skin = (rows > 40) & (rows < 160) & (cols > 50) & (cols < 250)
    depth[on_skin] = plane[on_skin]
    # a board's triangle without depth inside the skin, and a notch at its edge open to
    # the room
    hole = np.zeros((h, w), np.uint8)
    cv2.fillPoly(hole, [np.array([[120, 70], [180, 70], [150, 122]], np.int32)], 1)
    depth[hole > 0] = 0
    notch = (rows > 40) & (rows < 100) & (cols > 225) & (cols < 250)
    depth[notch] = 1.5
    return depth, plane, hole > 0, notch


def test_a_hole_of_a_boards_size_becomes_skin_at_the_depth_around_it():
    depth, plane, hole, notch = _scene()
    skin = depth_gate(depth)
    assert not skin[hole].any()
    filled_skin, filled_depth = skin_holes_filled(depth, skin, 60.0)
    assert filled_skin[hole].all()
    assert np.abs(filled_depth[hole] - plane[hole]).max() < 0.003
    # the room, and the notch that shows the room, keep their depth and stay out
    assert not filled_skin[notch].any()
    assert not filled_skin[depth > 1.0].any()
    assert np.array_equal(filled_depth[~hole], depth[~hole])


def test_no_skin_or_no_hole_leaves_all_as_it_was():
    depth, _, _, _ = _scene()
    nothing = np.zeros_like(depth, bool)
    skin, out = skin_holes_filled(depth, nothing, 60.0)
    assert not skin.any() and out is depth
    whole = np.where(depth > 0, depth, 0.4).astype(np.float32)
    skin, out = skin_holes_filled(whole, depth_gate(whole), 60.0)
    assert np.array_equal(skin, depth_gate(whole)) and out is whole


def test_a_ball_beside_the_skin_is_a_surface_of_its_own_flying_pixels_join_nothing():
    h, w = 200, 300
    rows, cols = np.mgrid[0:h, 0:w]
    # the skin steeply tilted (2.5 mm a pixel, as at 80 degrees) and a ball 3 cm behind it,
    # touching it in the image, with a line of flying pixels between them
    depth = (0.5 + 0.0025 * (cols - 100)).astype(np.float32)
    skin_side = cols < 150
    ball = ~skin_side & ((rows - 100) ** 2 + (cols - 200) ** 2 < 60**2)
    depth[~skin_side] = 1.5
    depth[ball] = depth[100, 149] + 0.03
    depth[95:105, 150] = depth[100, 149] + 0.015
    skin = depth_gate(depth, (0.2, 0.9))
    labels = skin_surfaces(depth, skin)
    assert len(np.unique(labels[skin_side & (cols < 140)])) == 1
    assert labels[100, 50] != labels[100, 200]
    assert labels[100, 200] > 0 and labels[100, 50] > 0


def test_pads_on_a_surface_without_two_filled_modules_are_dropped():
    pitch = 12.0
    surfaces = np.zeros((200, 400), np.int32)
    surfaces[:, :200] = 1
    surfaces[:, 200:] = 2
    # two whole modules on surface 1; on surface 2 blobs on a lattice of their own and one
    # module's worth that fills a module by chance
    skin = np.vstack([MODULE_PADS * pitch + [60, 100], MODULE_PADS * pitch + [140, 100]])
    blobs = np.stack(np.meshgrid(np.arange(230, 380, 15.0), np.arange(40, 160, 15.0)), -1)
    chance = MODULE_PADS * pitch + [300, 175]
    uv = np.vstack([skin, blobs.reshape(-1, 2), chance])
    pattern = PadPattern(PATTERN.pitch_m, PATTERN.radius_m, MODULE_PADS)
    radius_map = np.full(surfaces.shape, pitch * pattern.radius_pitches)
    keep = on_skin_surfaces(uv, surfaces, pattern, radius_map)
    assert keep[: len(skin)].all() and not keep[len(skin) :].any()
    # no surface holds two filled modules: nothing is dropped
    keep = on_skin_surfaces(uv[10:], surfaces, pattern, radius_map)
    assert keep.all()


def _touching_box(contact_rows):
    # the skin on the left and a box at the same depth on the right, a jump (a 2 cm step)
    # along their border except over ``contact_rows``, where they touch; a thin rod apart
    # from both at the bottom
    h, w = 200, 300
    depth = np.full((h, w), 0.40, np.float32)
    depth[:, 150:] = 0.40
    border = np.zeros((h, w), bool)
    border[:, 148:152] = True
    border[contact_rows, 148:152] = False
    depth[border] = 0.42
    depth[190:193, 20:280] = 0.40
    depth[185:190] = 1.5
    depth[193:] = 1.5
    skin = depth_gate(depth, (0.2, 0.9))
    return depth, skin


def test_a_box_touching_the_skin_through_a_narrow_neck_is_a_surface_of_its_own():
    depth, skin = _touching_box(slice(90, 98))
    joined = skin_surfaces(depth, skin)
    assert joined[100, 50] == joined[100, 250]
    labels = skin_surfaces(depth, skin, neck_px=15.0)
    assert labels[100, 50] > 0 and labels[100, 250] > 0
    assert labels[100, 50] != labels[100, 250]
    # every pixel on a surface keeps one (the neck's too); each side keeps one label
    assert np.array_equal(labels > 0, joined > 0)
    assert len(np.unique(labels[20:180, 20:140])) == 1
    assert len(np.unique(labels[20:180, 160:280])) == 1
    # the rod, thinner than the disc and apart from both, stays apart
    rod = labels[191, 30:270]
    assert len(np.unique(rod)) == 1 and rod[0] not in (labels[100, 50], labels[100, 250])


def test_skin_touching_wider_than_the_neck_stays_one_surface():
    depth, skin = _touching_box(slice(60, 140))
    labels = skin_surfaces(depth, skin, neck_px=15.0)
    assert labels[100, 50] == labels[100, 250] > 0


def test_a_texture_that_fills_two_modules_by_chance_among_many_blobs_is_not_skin():
    pitch = 12.0
    surfaces = np.zeros((200, 500), np.int32)
    surfaces[:, :200] = 1
    surfaces[:, 200:] = 2
    skin = np.vstack([MODULE_PADS * pitch + [60, 100], MODULE_PADS * pitch + [140, 100]])
    # a mottled ball: blobs at random, as dense as a texture's, two modules' worth filled
    # among them
    rng = np.random.default_rng(3)
    chance = np.vstack([MODULE_PADS * pitch + [300, 60], MODULE_PADS * pitch + [400, 140]])
    blobs = rng.uniform([220, 20], [480, 180], size=(400, 2))
    blobs = blobs[cKDTree(chance).query(blobs)[0] > pitch][:200]
    uv = np.vstack([skin, blobs, chance])
    pattern = PadPattern(PATTERN.pitch_m, PATTERN.radius_m, MODULE_PADS)
    on_ball = module_support(uv[len(skin) :], pitch, MODULE_PADS) >= len(MODULE_PADS) - 1
    assert on_ball.sum() >= 2 * (len(MODULE_PADS) - 1) and on_ball.mean() < 0.15
    radius_map = np.full(surfaces.shape, pitch * pattern.radius_pitches)
    keep = on_skin_surfaces(uv, surfaces, pattern, radius_map)
    assert keep[: len(skin)].all() and not keep[len(skin) :].any()


def _skin_beside_a_mottled_box(seed, pitch):
    # a strip of 6 boards with pads (left) and, at the same depth but a surface of its own,
    # a box mottled with dark blobs of the pads' size, about a pitch apart (right): it
    # holds 15 times as many blobs as the skin has pads
    image, places, _ = drawn_tiling(pitch, seed, pads="lighter")
    rng = np.random.default_rng(seed + 10)
    h, w = image.shape[:2]
    box = np.empty_like(image)
    box[:] = rng.integers(40, 216, 3)
    blob = np.clip(box[0, 0].astype(int) - 60, 0, 255).tolist()
    grid = hex_lattice(pitch * 0.95, np.array([10.0, 10.0]), 34, 38, 7.0)
    grid = grid[(grid[:, 0] > 8) & (grid[:, 0] < w - 8) & (grid[:, 1] > 8) & (grid[:, 1] < h - 8)]
    grid += rng.normal(0, 0.3 * pitch, grid.shape)
    radius = PATTERN.radius_pitches * pitch
    for u, v in grid:
        size = int(round(radius * rng.uniform(0.8, 1.2)))
        cv2.circle(box, (int(u), int(v)), size, blob, -1, cv2.LINE_AA)
    box = np.clip(box + rng.normal(0, 4, box.shape), 0, 255).astype(np.uint8)
    color = np.hstack([image, cv2.GaussianBlur(box, (0, 0), 0.7)])
    depth = np.full(color.shape[:2], 0.40, np.float32)
    depth[:, w - 1 : w + 1] = 0.46
    return color, depth, places.reshape(-1, 2), w


def test_the_skin_beside_a_mottled_box_at_its_depth_is_found_not_the_box():
    # the box's blobs outnumber the pads and set the typical pad of a first pass, which
    # then finds no skin; the pass without the box's surface finds it
    pitch = 13.0
    pattern = PadPattern(
        PATTERN.pitch_m, PATTERN.radius_m, MODULE_PADS, module_outline=MODULE_OUTLINE
    )
    fx = pitch * 0.40 / PATTERN.pitch_m
    for seed in (0, 4):
        color, depth, truth, width = _skin_beside_a_mottled_box(seed, pitch)
        found = pattern_detections(color, depth, fx, pattern).of_kind("taxel").uv
        recall, precision, _ = matched(found, truth, pitch)
        assert recall >= 0.95 and precision >= 0.95, seed
        assert not (found[:, 0] > width + 2).any(), seed


def test_depth_ranges_nearest_first_a_box_then_the_skin_then_the_room():
    depth = np.full((200, 300), 1.1, np.float32)
    depth[20:120, 20:140] = 0.30  # a box in front
    depth[60:180, 150:290] = 0.60  # the skin
    ranges = depth_ranges(depth, 3)
    assert len(ranges) == 3
    inside = [[low <= d <= high for low, high in ranges] for d in (0.30, 0.60, 1.1)]
    assert inside == [[True, False, False], [False, True, False], [False, False, True]]
    assert depth_ranges(np.zeros((50, 50), np.float32), 3) == []
