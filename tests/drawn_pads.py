"""Drawn skin for the detector's tests: lattices of pads in several looks, with their known
centres (tests/ is on the path through its conftest.py)."""

import cv2
import numpy as np
from scipy.spatial import cKDTree

from skincal.detect.pattern import PadPattern
from skincal.model.module_geometry import TRIANGLE_10PAD

PATTERN = PadPattern(TRIANGLE_10PAD.pitch_m, TRIANGLE_10PAD.taxel_radius_m)


def hex_lattice(pitch_px, origin, rows, cols, angle_deg):
    """(N, 2) pixel centres of a triangular lattice, turned by ``angle_deg``."""
    a = np.radians(angle_deg)
    e1 = pitch_px * np.array([np.cos(a), np.sin(a)])
    e2 = pitch_px * np.array([np.cos(a + np.pi / 3), np.sin(a + np.pi / 3)])
    return np.array(
        [origin + i * e1 + j * e2 - (j // 2) * e1 for j in range(rows) for i in range(cols)]
    )


def drawn_skin(look, pitch_px, seed, shape=(300, 320), squash=1.0):
    """An RGB image with a lattice of pads of ``look`` and clutter; and the pad centres.
    ``squash`` < 1: the skin seen obliquely, the lattice and its pads (ellipses) shortened
    to that share along the image's rows (a plane at arccos(squash) to the view)."""
    rng = np.random.default_rng(seed)
    board = rng.integers(0, 256, 3)
    image = np.empty((*shape, 3), np.uint8)
    image[:] = rng.integers(0, 256, 3)  # the background: some other hue
    centres = hex_lattice(pitch_px, np.array([60.0, 50.0]), 5, 6, rng.uniform(-20, 20))
    centres[:, 1] = 50.0 + squash * (centres[:, 1] - 50.0)
    x0, y0 = centres.min(0) - pitch_px * 0.7
    x1, y1 = centres.max(0) + pitch_px * 0.7
    cv2.rectangle(image, (int(x0), int(y0)), (int(x1), int(y1)), [int(c) for c in board], -1)
    radius = PATTERN.radius_pitches * pitch_px * rng.uniform(0.85, 1.15)
    darker = np.clip(board.astype(int) - 70, 0, 255)
    lighter = np.clip(board.astype(int) + 70, 0, 255)
    for u, v in centres:
        centre = (int(round(u * 16)), int(round(v * 16)))
        axes = (int(round(radius * 16)), int(round(radius * squash * 16)))
        fill = {"lighter": lighter, "darker": darker}.get(look, darker)
        # outlined: a thin dark ring on the board's own colour
        thickness = 1 if look == "outlined" else -1
        cv2.ellipse(
            image, centre, axes, 0, 0, 360, [int(c) for c in fill], thickness, cv2.LINE_AA, 4
        )
    # clutter beside the skin: bright lines and a few lone discs of the pads' size
    for _ in range(4):
        p, q = rng.integers(0, [shape[1], shape[0]], (2, 2))
        p[1], q[1] = rng.integers(int(y1) + 4, shape[0], 2)
        cv2.line(image, tuple(int(c) for c in p), tuple(int(c) for c in q), (240, 240, 240), 2)
    for u in rng.uniform(10, shape[1] - 10, 3):
        cv2.circle(image, (int(u), int(y1 + 2 * pitch_px)), int(radius), (20, 20, 20), -1)
    noisy = image.astype(float) + rng.normal(0, 3, image.shape)
    image = cv2.GaussianBlur(np.clip(noisy, 0, 255).astype(np.uint8), (0, 0), 0.7)
    return image, centres, radius


def matched(found_uv, centres, pitch_px):
    """(recall, precision, median error px) at a third of a pitch."""
    if not len(found_uv):
        return 0.0, 0.0, np.inf
    distance, _ = cKDTree(found_uv).query(centres)
    back, _ = cKDTree(centres).query(found_uv)
    near = distance < pitch_px / 3
    return near.mean(), (back < pitch_px / 3).mean(), float(np.median(distance[near]))


MODULE_PADS = TRIANGLE_10PAD.offsets_m[TRIANGLE_10PAD.taxel_pads] / TRIANGLE_10PAD.pitch_m
MODULE_OUTLINE = TRIANGLE_10PAD.outline_gui * TRIANGLE_10PAD.gui_unit_m / TRIANGLE_10PAD.pitch_m


def drawn_boards(look, pitch_px, seed, gap_m=0.5e-3):
    """Four modules of 10 pads (``look``: "lighter" discs or "outlined" rings) on their
    triangular boards, each turned at random, on a shell of another colour and brightness,
    each board ``gap_m`` inside the module's outline (as mounted: the shell shows between
    modules), so the outer pads' outlines nearly touch the shell. Returns the image, the
    pad centres (40, 2) pixels, each pad's module (40,) and the pad radius in pixels."""
    rng = np.random.default_rng(seed)
    shell, board = (200, 110, 110), (30, 110, 60)
    image = np.empty((400, 420, 3), np.uint8)
    image[:] = shell
    radius = PATTERN.radius_pitches * pitch_px
    # the board's outline moved in by the gap (a triangle: scaled about its centroid)
    centroid = MODULE_OUTLINE.mean(axis=0)
    inradius = abs(MODULE_OUTLINE[0, 1] - centroid[1])
    board_outline = centroid + (MODULE_OUTLINE - centroid) * (
        1 - gap_m / TRIANGLE_10PAD.pitch_m / inradius
    )
    sub = 16  # cv2's fixed-point drawing: 4 fractional bits
    centres, modules = [], []
    for module, origin in enumerate([(120, 120), (300, 120), (120, 290), (300, 290)]):
        angle = rng.uniform(0, 2 * np.pi)
        turn = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        origin = np.array(origin, float) + rng.uniform(-5, 5, 2)
        corners = board_outline @ turn.T * pitch_px + origin
        cv2.fillPoly(image, [np.round(corners * sub).astype(np.int32)], board, cv2.LINE_AA, 4)
        pads = MODULE_PADS @ turn.T * pitch_px + origin
        fill = [c + 90 for c in board] if look == "lighter" else [c - 25 for c in board]
        thickness = -1 if look == "lighter" else 1
        for u, v in pads:
            centre = (int(round(u * sub)), int(round(v * sub)))
            cv2.circle(image, centre, int(round(radius * sub)), fill, thickness, cv2.LINE_AA, 4)
        centres.append(pads)
        modules += [module] * len(pads)
    noisy = image.astype(float) + rng.normal(0, 3, image.shape)
    image = cv2.GaussianBlur(np.clip(noisy, 0, 255).astype(np.uint8), (0, 0), 0.6)
    return image, np.vstack(centres), np.array(modules), radius


def radial_offsets(found_uv, centres, modules, max_px=2.0):
    """(M,) float: for each centre matched within ``max_px`` (not its module's centre pad),
    how far the pad found lies out from its module's centre, over its true distance from
    it: 0.01 is a module found 1 % too large."""
    distance, index = cKDTree(found_uv).query(centres)
    offsets = []
    for module in np.unique(modules):
        mine = modules == module
        middle = centres[mine].mean(axis=0)
        for k in np.flatnonzero(mine & (distance < max_px)):
            out = centres[k] - middle
            length = np.linalg.norm(out)
            if length > 1.0:
                offsets.append((found_uv[index[k]] - centres[k]) @ out / length**2)
    return np.array(offsets)


def drawn_tiling(pitch_px, seed, pads=None, squash=1.0, gap_pitches=0.35, shape=(420, 460)):
    """A strip of 6 modules' boards as the skin tiles them (each beside one turned half
    round, ``gap_pitches`` of shell between: iCub's module centres lie 18-19.5 mm apart,
    two inradii are 16.2), of a random board and shell colour, turned at random
    and shortened to ``squash`` along the image's rows (skin seen obliquely); ``pads``
    None (the pads do not show: a gold flexible board seen from afar), "lighter" discs or
    "outlined" rings. Returns the image, the true places of every board's taxels (6, 10, 2)
    pixels and each board's map from the pattern's frame (6, 2, 3)."""
    rng = np.random.default_rng(seed)
    shell = rng.integers(40, 216, 3)
    board = np.clip(shell + rng.choice([-1, 1], 3) * rng.integers(25, 60, 3), 0, 255)
    # the skin's tiling
    angle = rng.uniform(0, 2 * np.pi)
    turn = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    view = np.diag([1.0, squash]) @ turn * pitch_px
    # the strip along the pattern's x: each board the last one turned half round about the
    # middle of its edge furthest along x (the edge they share)
    linear, origin = (
        np.eye(2),
        np.array([-2.5 * np.linalg.norm(MODULE_OUTLINE[1] - MODULE_OUTLINE[0]) / 2, 0.0]),
    )
    frames = []
    for _ in range(6):
        frames.append((linear.copy(), origin.copy()))
        corners = MODULE_OUTLINE @ linear.T + origin
        middles = (corners + np.roll(corners, -1, axis=0)) / 2
        middle = middles[np.argmax(middles[:, 0])]
        outward = (middle - origin) / np.linalg.norm(middle - origin)
        linear, origin = -linear, 2 * (middle + outward * gap_pitches / 2) - origin
    centre = np.array(shape[::-1], float) / 2 + rng.uniform(-5, 5, 2)
    # drawn 8 times larger and averaged down: each pixel the share of it the board covers
    # (OpenCV's anti-aliased polygons put their edges a fraction of a pixel off)
    fine = 8
    large = np.empty((shape[0] * fine, shape[1] * fine, 3), np.uint8)
    large[:] = shell
    places, maps = [], []
    for local, shift in frames:
        affine = np.c_[view @ local, view @ shift + centre]
        corners = MODULE_OUTLINE @ affine[:, :2].T + affine[:, 2]
        cv2.fillPoly(
            large, [np.round(corners * fine + (fine - 1) / 2).astype(np.int32)], board.tolist()
        )
        on_board = MODULE_PADS @ affine[:, :2].T + affine[:, 2]
        if pads is not None:
            fill = np.clip(board + 80, 0, 255) if pads == "lighter" else np.clip(board - 60, 0, 255)
            radius = PATTERN.radius_pitches * pitch_px * fine
            for u, v in on_board * fine + (fine - 1) / 2:
                axes = (int(round(radius)), int(round(radius * squash)))
                width = -1 if pads == "lighter" else fine
                cv2.ellipse(
                    large, (int(round(u)), int(round(v))), axes, 0, 0, 360, fill.tolist(), width
                )
        places.append(on_board)
        maps.append(affine)
    image = cv2.resize(large, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)
    noisy = image.astype(float) + rng.normal(0, 4, image.shape)
    image = cv2.GaussianBlur(np.clip(noisy, 0, 255).astype(np.uint8), (0, 0), 0.7)
    return image, np.array(places), np.array(maps)
