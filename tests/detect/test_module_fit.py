"""Modules completed from their pads found (``detect.module_fit``): drawn modules of the iCub
triangle whose faint pads geometry misses get them back at their known centres, and a module
drawn without some of its pads gets none where nothing is drawn."""

from dataclasses import replace

import cv2
import numpy as np
from scipy.spatial import cKDTree

from drawn_pads import PATTERN
from skincal.detect.module_fit import (
    between_points,
    completed_modules,
    layout_symmetries,
    likeness_map,
    module_support,
    on_module_places,
    placements,
    thermal_pads,
)
from skincal.detect.pattern import (
    colour_like_highlit,
    colour_like_reference,
    find_pads,
    of_pads_colour,
    pad_chroma,
    radial_profiles,
)
from skincal.model.module_geometry import TRIANGLE_10PAD

MODULE = TRIANGLE_10PAD.offsets_m[TRIANGLE_10PAD.taxel_pads] / TRIANGLE_10PAD.pitch_m
WITH_MODULES = replace(PATTERN, module_pads=MODULE)


def placed(origin, angle_deg, pitch_px, points=MODULE):
    """(K, 2) pixels: ``points`` (K, 2) in the module's pitches (default its 10 taxels),
    turned by ``angle_deg``, scaled to ``pitch_px`` and moved to ``origin``."""
    a = np.radians(angle_deg)
    turn = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return points @ turn.T * pitch_px + origin


def drawn_modules(seed, pitch_px=24.0):
    """A strip of four outlined modules on a board, side by side as on a skin patch (their
    nearest pads 1.3 pitches apart), turned at random; in three, three pads drawn faint (a
    fifth of their outline); in the fourth, three pads not drawn. Returns the image, the
    faint centres, the undrawn centres, all drawn centres and the pad radius."""
    rng = np.random.default_rng(seed)
    image = np.empty((420, 460, 3), np.uint8)
    image[:] = (180, 150, 60)
    radius = PATTERN.radius_pitches * pitch_px
    angle = rng.uniform(-30, 30)
    along = np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle))])
    faint, undrawn, drawn = [], [], []
    for m in range(4):
        origin = np.array([230.0, 210.0]) + (m - 1.5) * 4.3 * pitch_px * along
        centres = placed(origin, angle, pitch_px)
        chosen = rng.choice(10, 3, replace=False)
        for k, (u, v) in enumerate(centres):
            if k in chosen and m == 3:
                undrawn.append((u, v))
                continue
            (faint if k in chosen else drawn).append((u, v))
            colour = [int(c) - 90 for c in (180, 150, 60)]
            centre, axes = (int(u * 16), int(v * 16)), (int(radius * 16),) * 2
            end = 75 if k in chosen else 360
            start = rng.uniform(0, 360)
            cv2.ellipse(image, centre, axes, 0, start, start + end, colour, 1, cv2.LINE_AA, 4)
    noisy = image.astype(float) + rng.normal(0, 3, image.shape)
    image = cv2.GaussianBlur(np.clip(noisy, 0, 255).astype(np.uint8), (0, 0), 0.7)
    return image, np.array(faint), np.array(undrawn), np.array(drawn + faint), radius


def test_faint_pads_of_modules_found_and_none_where_nothing_is_drawn():
    pitch_px = 24.0
    for seed in (1, 2):
        image, faint, undrawn, drawn, radius = drawn_modules(seed, pitch_px)
        found = find_pads(image, PATTERN, radius_px=radius)
        near = lambda points, uv: cKDTree(uv).query(points)[0] < pitch_px / 3  # noqa: E731
        missed = ~near(faint, found.uv)
        assert missed.sum() >= 3, "geometry alone should miss some faint pads"
        completed = find_pads(image, WITH_MODULES, radius_px=radius)
        assert near(faint[missed], completed.uv).mean() >= 0.75, seed
        assert not near(undrawn, completed.uv).any(), seed
        # every pad lies on a drawn pad (a faint one's centre, from a fifth of its outline,
        # within a quarter pitch), most within a pixel
        distance = cKDTree(drawn).query(completed.uv)[0]
        assert len(completed) > len(found), seed
        assert distance.max() < pitch_px / 4 and np.median(distance) < 1.0, (seed, distance)
        assert len(completed.votes) == len(completed.likeness) == len(completed.uv)


def test_completion_keeps_found_pads_and_adds_to_them():
    image, faint, _, _, radius = drawn_modules(4)
    found = find_pads(image, PATTERN, radius_px=radius)
    completed = completed_modules(image, found, MODULE)
    assert np.array_equal(completed.uv[: len(found)], found.uv)
    assert len(completed) >= len(found)


def test_likeness_map_is_the_profile_likeness_everywhere():
    image, _, _, drawn, radius = drawn_modules(3)
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255
    typical = radial_profiles(gray, drawn, radius).mean(axis=0)
    typical /= np.linalg.norm(typical)
    points = np.vstack([drawn[:8], drawn[:8] + radius])  # on pads, and off them
    dense = likeness_map(gray, radius, typical)
    at_points = dense[np.round(points[:, 1]).astype(int), np.round(points[:, 0]).astype(int)]
    exact = radial_profiles(gray, np.round(points), radius) @ typical
    assert np.abs(at_points - exact).max() < 0.1


def test_placements_put_the_layout_back_where_it_was_drawn():
    truth = placed(np.array([50.0, 60.0]), 37.0, 20.0)
    similarity = placements(truth[:2], 20.0, MODULE)  # two neighbouring pads: 0 and 1
    z = (MODULE[:, 0] + 1j * MODULE[:, 1])[None] * similarity[:, :1] + similarity[:, 1:]
    errors = np.abs(z - (truth[:, 0] + 1j * truth[:, 1])[None]).max(axis=1)
    assert errors.min() < 1e-9
    # the module's places between pads: the centres of its 9 small triangles
    assert between_points(MODULE).shape == (9, 2)


def test_detections_off_the_seeds_modules_are_not_on_their_places():
    pitch_px = 20.0
    origin = np.array([100.0, 90.0])
    truth = placed(origin, 25.0, pitch_px)
    seeds, others = truth[:6], truth[6:]
    centre = truth.mean(axis=0)
    # the centres of three of the module's small triangles, where it has no pad, and three
    # points 3.5 pitches from its centre (a shell's edge beside the skin)
    between = placed(origin, 25.0, pitch_px, between_points(MODULE)[:3])
    outside = centre + 3.5 * pitch_px * np.c_[np.cos([0.3, 2.4, 4.4]), np.sin([0.3, 2.4, 4.4])]
    uv = np.vstack([others, between, outside])
    kept = on_module_places(uv, seeds, pitch_px, MODULE)
    assert kept.tolist() == [True] * len(others) + [False] * 6
    # nothing to place a module over: nothing kept, of the right shape
    assert on_module_places(uv, seeds[:2], pitch_px, MODULE).shape == (len(uv),)
    assert not on_module_places(uv, seeds[:2], pitch_px, MODULE).any()


THERMAL = TRIANGLE_10PAD.offsets_m[TRIANGLE_10PAD.thermal_pads] / TRIANGLE_10PAD.pitch_m


def drawn_module_with_thermal_pads(angle_deg, thermal=True, pitch_px=24.0):
    """One outlined module turned by ``angle_deg``, with its two small thermal pads drawn
    (or not); the pads as ``find_pads`` gives them, the thermal centres and their radius."""
    image = np.empty((240, 240, 3), np.uint8)
    image[:] = (180, 150, 60)
    radius = PATTERN.radius_pitches * pitch_px
    origin = np.array([120.0, 120.0])
    dark = (90, 60, 0)
    for u, v in placed(origin, angle_deg, pitch_px):
        cv2.circle(image, (int(u * 16), int(v * 16)), int(radius * 16), dark, 1, cv2.LINE_AA, 4)
    thermal_centres = placed(origin, angle_deg, pitch_px, THERMAL)
    thermal_radius = 0.5 * radius  # 1.1 against 2.2 GUI units
    if thermal:
        for u, v in thermal_centres:
            centre = (int(u * 16), int(v * 16))
            cv2.circle(image, centre, int(thermal_radius * 16), dark, 1, cv2.LINE_AA, 4)
    rng = np.random.default_rng(int(angle_deg))
    image = np.clip(image + rng.normal(0, 3, image.shape), 0, 255).astype(np.uint8)
    found = find_pads(image, PATTERN, radius_px=radius)
    return image, found, thermal_centres, thermal_radius


def test_thermal_pads_found_where_the_placed_module_puts_them():
    for angle in (10.0, 75.0, 200.0):
        image, found, truth, radius = drawn_module_with_thermal_pads(angle)
        assert len(found) == 10, (angle, len(found))
        thermal = thermal_pads(image, found, MODULE, THERMAL, radius)
        assert len(thermal) == 2, angle
        assert cKDTree(truth).query(thermal)[0].max() < 2.0, angle
        # the thermal pads undrawn: the image does not tell the turn, none is given
        image, found, _, radius = drawn_module_with_thermal_pads(angle, thermal=False)
        assert thermal_pads(image, found, MODULE, THERMAL, radius).shape == (0, 2), angle


def test_the_triangle_has_six_symmetries_its_thermal_pads_break():
    symmetries = layout_symmetries(MODULE)
    assert len(symmetries) == 6 and symmetries[0] == (1, 0, False)
    z = THERMAL[:, 0] + 1j * THERMAL[:, 1]
    sets: list[np.ndarray] = []
    for a, b, mirrored in symmetries:
        moved = a * (np.conj(z) if mirrored else z) + b
        if not any(np.abs(moved[:, None] - other[None]).min(axis=1).max() < 0.1 for other in sets):
            sets.append(moved)
    assert len(sets) == 3  # a mirror keeps them: three turns are told apart


def drawn_modules_in_a_highlight(seed, pitch_px=24.0):
    """Four modules of copper discs on a green board, in a strip (as ``drawn_modules``), the
    second under a highlight (the light's grey added, up to 120 of 255: its pads lose the
    copper's colour, not their place); in the third, the pad nearest the highlight is a grey
    bolt's head. Returns the image, the highlit module's centres, the bolt's centre and the
    pad radius."""
    rng = np.random.default_rng(seed)
    board, copper, bolt = (30, 90, 40), (150, 80, 40), (130, 125, 120)
    image = np.empty((420, 460, 3), np.float64)
    image[:] = board
    radius = PATTERN.radius_pitches * pitch_px
    angle = rng.uniform(-30, 30)
    along = np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle))])
    modules = [
        placed(np.array([230.0, 210.0]) + (m - 1.5) * 4.3 * pitch_px * along, angle, pitch_px)
        for m in range(4)
    ]
    highlit = modules[1]
    bolt_at = int(np.argmin(np.linalg.norm(modules[2] - highlit.mean(axis=0), axis=1)))
    for m, centres in enumerate(modules):
        for k, (u, v) in enumerate(centres):
            colour = bolt if (m, k) == (2, bolt_at) else copper
            centre, axes = (int(u * 16), int(v * 16)), (int(radius * 16),) * 2
            cv2.ellipse(image, centre, axes, 0, 0, 360, colour, -1, cv2.LINE_AA, 4)
    yy, xx = np.mgrid[: image.shape[0], : image.shape[1]]
    u0, v0 = highlit.mean(axis=0)
    light = 120.0 * np.exp(-0.5 * ((xx - u0) ** 2 + (yy - v0) ** 2) / (1.5 * pitch_px) ** 2)
    image += light[:, :, None] + rng.normal(0, 3, image.shape)
    image = cv2.GaussianBlur(np.clip(image, 0, 255).astype(np.uint8), (0, 0), 0.7)
    return image, highlit, modules[2][bolt_at], radius


def test_pads_in_a_highlight_found_and_a_grey_bolt_not():
    pitch_px = 24.0
    for seed in (1, 2):
        image, highlit, bolt, radius = drawn_modules_in_a_highlight(seed, pitch_px)
        near = lambda points, uv: cKDTree(uv).query(points)[0] < pitch_px / 3  # noqa: E731
        completed = find_pads(image, WITH_MODULES, radius_px=radius)
        assert near(highlit, completed.uv).sum() >= 9, seed
        assert not near(bolt[None], completed.uv).any(), seed
        # the highlit pads are off the copper's colour, the bolt on the way to the light's
        others = completed.uv[~near(completed.uv, highlit)]
        reference = pad_chroma(image, others, radius)
        assert (~colour_like_reference(pad_chroma(image, highlit, radius), reference)).sum() >= 5
        assert colour_like_highlit(pad_chroma(image, bolt[None], radius), reference).all()


def test_a_blob_unlike_the_pads_about_it_is_refused_though_modules_differ_in_colour():
    # four modules of pads in four batch colours, so unlike that the capture's pads
    # spread wide in colour; a salmon blob on the shell a pitch beyond the green module's
    # edge lies within that spread, but is unlike every pad about it
    pitch_px = 24.0
    image = np.empty((420, 460, 3), np.uint8)
    image[:] = (190, 100, 90)
    radius = PATTERN.radius_pitches * pitch_px
    colours = [(200, 150, 100), (150, 190, 100), (120, 190, 120), (180, 180, 95)]
    along = np.array([1.0, 0.0])
    modules = [
        placed(np.array([230.0, 210.0]) + (m - 1.5) * 4.3 * pitch_px * along, 0.0, 24.0)
        for m in range(4)
    ]
    for centres, colour in zip(modules, colours, strict=True):
        for u, v in centres:
            cv2.circle(image, (int(round(u)), int(round(v))), int(round(radius)), colour, -1)
    pads = np.vstack(modules)
    edge = modules[2][np.argmax(modules[2][:, 1])]
    blob = edge + np.array([0.0, pitch_px])
    cv2.circle(
        image, (int(round(blob[0])), int(round(blob[1]))), int(round(radius)), (235, 135, 120), -1
    )
    uv = np.vstack([pads, blob])
    chroma = pad_chroma(image, uv, radius)
    assert colour_like_reference(chroma, chroma)[-1], (
        "the blob should lie within the pads' wide spread"
    )
    kept = of_pads_colour(image, uv, radius, pitch_px)
    assert not kept[-1]
    assert kept[:-1].sum() >= len(pads) - 2


def drawn_skin_beside_clutter(seed, pitch_px, clutter_colour, on_lattice):
    """Three modules of copper discs on a green board, in a strip, and, four pitches below
    them, 36 discs of ``clutter_colour`` on a box: on a lattice of the skin's pitch
    (``on_lattice``) or scattered at random, at least 0.6 pitches apart. Returns the image,
    the pads' centres, the clutter's centres and the pad radius."""
    rng = np.random.default_rng(seed)
    board, copper = (30, 90, 40), (150, 80, 40)
    image = np.empty((460, 520, 3), np.float64)
    image[:] = board
    radius = PATTERN.radius_pitches * pitch_px
    along = np.array([1.0, 0.0])
    pads = np.vstack(
        [
            placed(np.array([260.0, 110.0]) + (m - 1) * 4.3 * pitch_px * along, 0.0, pitch_px)
            for m in range(3)
        ]
    )
    top = pads[:, 1].max() + 4 * pitch_px
    if on_lattice:
        rows, cols = np.mgrid[:4, :9]
        rows, cols = rows.ravel(), cols.ravel()
        clutter = np.c_[cols * pitch_px + (rows % 2) * pitch_px / 2, rows * pitch_px * 0.866]
        clutter = clutter + np.array([150.0, top])
    else:
        clutter = []
        while len(clutter) < 36:
            point = rng.uniform([120.0, top], [400.0, top + 3.5 * pitch_px])
            if all(np.linalg.norm(point - q) >= 0.6 * pitch_px for q in clutter):
                clutter.append(point)
        clutter = np.array(clutter)
    cv2.rectangle(
        image,
        (100, int(top - pitch_px)),
        (420, int(top + 4.2 * pitch_px)),
        tuple(0.8 * np.array(clutter_colour)),
        -1,
    )
    for centres, colour in ((pads, copper), (clutter, clutter_colour)):
        for u, v in centres:
            centre, axes = (int(u * 16), int(v * 16)), (int(radius * 16),) * 2
            cv2.ellipse(image, centre, axes, 0, 0, 360, colour, -1, cv2.LINE_AA, 4)
    image += rng.normal(0, 3, image.shape)
    image = cv2.GaussianBlur(np.clip(image, 0, 255).astype(np.uint8), (0, 0), 0.7)
    return image, pads, clutter, radius


def test_the_pads_colour_is_that_of_the_pads_their_modules_explain():
    # more pink blobs than copper pads: the median colour of all lies in the pink; the pads
    # weighed by how full their modules are set it on the copper
    pitch_px = 20.0
    for seed in (1, 2):
        image, pads, clutter, radius = drawn_skin_beside_clutter(
            seed, pitch_px, (200, 130, 160), on_lattice=False
        )
        uv = np.vstack([pads, clutter])
        weights = module_support(uv, pitch_px, MODULE)
        assert (weights[: len(pads)] == 10).all(), seed
        plain = of_pads_colour(image, uv, radius, pitch_px)
        assert plain[len(pads) :].any() or plain[: len(pads)].sum() < len(pads) - 2, seed
        kept = of_pads_colour(image, uv, radius, pitch_px, reference_weights=weights)
        assert kept[: len(pads)].sum() >= len(pads) - 2, seed
        assert not kept[len(pads) :].any(), seed


def test_a_pale_box_beside_the_skin_is_no_highlight_on_it():
    # pale discs on a lattice, between copper and the light's grey, four pitches from the
    # skin: the colour of a highlight on copper, but no plain pad lies among them
    pitch_px = 20.0
    pale = (190, 165, 150)
    image, pads, clutter, radius = drawn_skin_beside_clutter(1, pitch_px, pale, on_lattice=True)
    reference = pad_chroma(image, pads, radius)
    assert colour_like_highlit(pad_chroma(image, clutter, radius), reference).all()
    uv = np.vstack([pads, clutter])
    kept = of_pads_colour(
        image,
        uv,
        radius,
        pitch_px,
        reference_weights=np.r_[np.full(len(pads), 10), np.zeros(len(clutter))],
    )
    assert kept[: len(pads)].sum() >= len(pads) - 2
    assert not kept[len(pads) :].any()
