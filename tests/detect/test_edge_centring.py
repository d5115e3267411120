"""Pads centred on their own outlines (``detect.edge_centring``): drawn modules whose outer
pads nearly touch the shell are found at their true centres, not pulled towards or away from
the shell, so a module's size, and the depth scale read from it, stays right."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from drawn_pads import MODULE_OUTLINE, MODULE_PADS, PATTERN, drawn_boards, radial_offsets
from skincal.detect.edge_centring import RAYS, centred_on_edges, ray_angles, rays_on_board
from skincal.detect.module_fit import module_places
from skincal.detect.pattern import find_pads

WITH_BOARDS = replace(PATTERN, module_pads=MODULE_PADS, module_outline=MODULE_OUTLINE)


@pytest.mark.parametrize("look", ["lighter", "outlined"])
def test_pads_beside_the_shell_are_found_at_their_true_centres(look):
    # the rings' centres of these pads lay 0.9 % out (lighter) or 2 % in (outlined) from
    # their module's centre, 0.17-0.29 px median from the truth
    image, centres, modules, radius = drawn_boards(look, 13.0, seed=1)
    found = find_pads(image, WITH_BOARDS, radius_px=radius)
    distance = cKDTree(found.uv).query(centres)[0]
    assert (distance < 2.0).all(), distance
    assert np.median(distance) < 0.1, np.median(distance)
    assert abs(np.mean(radial_offsets(found.uv, centres, modules))) < 0.005


def test_rays_toward_the_board_edge_are_left_out():
    radius_pitches = PATTERN.radius_pitches
    corner = int(np.argmax(np.linalg.norm(MODULE_PADS, axis=1)))  # a corner pad
    centre = int(np.argmin(np.linalg.norm(MODULE_PADS, axis=1)))  # the centre pad
    kept = rays_on_board(
        np.array([corner, centre, -1]), np.zeros(3), radius_pitches, MODULE_PADS, MODULE_OUTLINE
    )
    assert kept.shape == (3, RAYS)
    assert kept[1].all() and not kept[2].any()
    # the corner pad: the ray towards the module's centre is kept, the one straight to the
    # nearest side of the board (1.16 pad radii away) not
    inward = np.arctan2(*(-MODULE_PADS[corner])[::-1])
    sides = np.roll(MODULE_OUTLINE, -1, axis=0) - MODULE_OUTLINE
    normals = np.c_[sides[:, 1], -sides[:, 0]] / np.linalg.norm(sides, axis=1)[:, None]
    gaps = np.einsum("ij,ij->i", MODULE_OUTLINE - MODULE_PADS[corner], normals)
    towards_side = np.arctan2(*normals[np.argmin(np.abs(gaps))][::-1])
    nearest = lambda a: int(np.argmin(np.abs(np.angle(np.exp(1j * (ray_angles() - a))))))  # noqa: E731
    assert kept[0, nearest(inward)] and not kept[0, nearest(towards_side)]
    assert 0.3 < kept[0].mean() < 0.8
    # the module turned in the image: the same rays, turned
    turned = rays_on_board(
        np.array([corner]), np.array([np.pi / 2]), radius_pitches, MODULE_PADS, MODULE_OUTLINE
    )
    assert np.array_equal(turned[0], np.roll(kept[0], RAYS // 4))


def test_modules_placed_name_each_pad_of_the_layout():
    image, centres, modules, radius = drawn_boards("lighter", 20.0, seed=2)
    pads, turn, _ = module_places(centres, 20.0, MODULE_PADS)
    assert (pads >= 0).all()
    # each module's pads are named once each, and the pad named sits where the layout says
    for module in range(4):
        mine = modules == module
        assert sorted(pads[mine]) == list(range(len(MODULE_PADS)))
        a = turn[mine][0]
        rotation = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        relative = centres[mine] - centres[mine][pads[mine] == 0]
        layout = (MODULE_PADS[pads[mine]] - MODULE_PADS[0]) @ rotation.T * 20.0
        assert np.abs(relative - layout).max() < 0.05


def test_nothing_to_fit_leaves_the_pads_where_they_are():
    image, centres, _, radius = drawn_boards("lighter", 13.0, seed=3)
    gray = image.mean(axis=2).astype(np.float32) / 255
    start = centres + 0.5
    none = np.zeros((len(centres), RAYS), bool)
    assert np.array_equal(centred_on_edges(gray, start, radius, none), start)
    assert centred_on_edges(gray, start[:3], radius).shape == (3, 2)
    assert centred_on_edges(gray, np.zeros((0, 2)), radius).shape == (0, 2)


def test_corner_pads_of_a_twin_frame_stay_on_their_pads():
    # copper skin on the twin's right upper leg: with each pad's outline size fitted on
    # its own, ten corner pads (the board's edge on two sides, rays on one side only) were
    # moved 3-5 px off their pads; a module's pads share their outline's size
    from skincal.detect.pattern_detector import pattern_detections
    from skincal.synth.parts import load_part
    from skincal.synth.twin import RenderSettings, Variant, render_capture

    settings = RenderSettings(
        1, (1280, 720), 5200304, "mixed", Variant(0.5, 1.0), skin_look="copper"
    )
    capture, truth, _ = render_capture(load_part("right_leg_upper"), settings)
    frame = capture.frames[0]
    found = pattern_detections(frame.color, frame.depth, capture.intrinsics.fx, WITH_BOARDS)
    true_uv = np.array([[v["u"], v["v"]] for v in truth["frames"][0]["visible"]])
    distance = cKDTree(true_uv).query(found.of_kind("taxel").uv)[0]
    off_their_pads = (distance > 3.0) & (distance < 0.4 * 14.9)
    assert off_their_pads.sum() <= 2, np.sort(distance[off_their_pads])
