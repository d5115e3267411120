"""The geometry stage (``detect.pattern``, then ``detect.module_outline``'s boards) with a
detector's call shape: pads sized by a user's hint, by the depth and the focal length, or by
a search, returned as ``Detections``."""

from __future__ import annotations

import numpy as np

# A group of pads this many pitches or more from every place of the boards that tile is
# not the skin's: two modules' width, where a patch of skin cut off by an occlusion or a
# seam (its own boards unseen) lies within one
FAR_PITCHES = 6.0
# A surface of the depth is the skin's where it holds this many modules filled by the pads:
# the skin is a tiling of modules, and one module filled by chance is the most the twin's
# textured clutter showed (a dimpled ball: 9 pads on one module, where the skin's surfaces
# held 40-220)
SKIN_MODULES = 2
# ... and where at least this share of its pads lie on modules they fill: most of the skin's
# pads do (0.37-0.81 of them on the skin's surfaces of the twin's 30 tuning frames), a
# texture's blobs, dense and at random, fill a module now and then (0.00-0.08 of them on
# the balls and cones that passed the count)
SKIN_FILLED_SHARE = 0.2
# Depth ranges tried for the skin, nearest first, until one holds a surface that is skin: a
# box in front of the skin, then the skin, then the room behind it
DEPTH_RANGES = 3
# Passes of the geometry stage at most, over those ranges and the surfaces within them
SKIN_PASSES = 4


def pattern_detections(color, depth, fx, pattern, pad_px: float | None = None):
    """``Detections`` from geometry alone (``detect.pattern.find_pads``): the pad radius in
    pixels from ``pad_px`` (a pad's diameter given by the user), else from the depth and
    focal length, else searched over ``PHOTO_RADIUS_RANGE_PX``; where ``pattern`` has a
    triangular board outline, with the pads of the boards seen by it
    (``with_outlined_modules``); with the module's thermal pads in ``pattern``, those the
    placed modules tell (``detect.module_fit.thermal_pads``). With depth, the skin is the
    nearest surface whose pads fill its modules (``on_skin_surfaces``): the nearest strong
    depth range first, then, where no surface there is skin, the next ones
    (``filters.depth_ranges``, ``DEPTH_RANGES`` in all)."""
    from skincal.detect.detector import Detections

    with_depth = pad_px is None and depth is not None and fx is not None and bool(np.any(depth > 0))
    if not with_depth:
        found = _pads_in_range(color, depth, fx, pattern, pad_px, None)[0]
    else:
        found = _skin_pads(color, depth, fx, pattern)
    taxels = Detections(
        found.uv, np.clip(found.likeness, 0.0, 1.0), np.full(len(found.uv), "taxel", dtype="<U7")
    )
    if pattern.module_thermal is None or pattern.module_pads is None or not len(found):
        return taxels
    from skincal.detect.module_fit import thermal_pads

    thermal_radius = found.radius_px * pattern.thermal_radius_m / pattern.radius_m
    thermal = thermal_pads(
        color, found, pattern.module_pads, pattern.module_thermal, thermal_radius
    )
    return Detections(
        np.vstack([taxels.uv, thermal]),
        np.r_[taxels.score, np.ones(len(thermal))],
        np.r_[taxels.kind, np.full(len(thermal), "thermal", dtype="<U7")],
    )


def _skin_pads(color, depth, fx, pattern):
    """``pattern_detections``' pads with depth: those of the first pass that sees a surface
    of skin, the skin confined to each of ``filters.depth_ranges`` in turn, within one
    range without the surface that held most pads of a pass that saw none (its texture
    then set the typical pad, and the skin beside it at the same depth was not found);
    ``SKIN_PASSES`` at most. None sees skin: the first pass's."""
    from skincal.detect.filters import depth_ranges

    first, passes = None, 0
    for depth_range in depth_ranges(depth, DEPTH_RANGES) or [None]:
        excluded = np.zeros(depth.shape, bool)
        while passes < SKIN_PASSES:
            found, skin_seen, busiest = _pads_in_range(
                color, depth, fx, pattern, None, depth_range, excluded
            )
            passes += 1
            if first is None:
                first = found
            if skin_seen is not False:
                # skin, or a pattern without modules to tell skin by
                return found
            if busiest is None:
                break
            excluded |= busiest
    return first


def _pads_in_range(color, depth, fx, pattern, pad_px, depth_range, excluded=None):
    """(``PadCandidates``, whether a surface of the skin was seen (None without depth or
    without the module's layout to tell it by), the pixels of the surface that held most
    pads where none was skin, or None): ``pattern_detections``' pads with the skin confined
    to ``depth_range`` (metres; the automatic one when None), less the pixels ``excluded``
    (H, W) bool."""
    from skincal.detect.filters import depth_gate, skin_holes_filled, skin_surfaces
    from skincal.detect.pattern import find_pads

    radius_px = None
    radius_map = squash = skin = surfaces = filled_skin = filled = None
    if pad_px is not None:
        radius_px = pad_px / 2
    elif depth is not None and fx is not None and np.any(depth > 0):
        # the skin is a surface of the depth range; there, a pad's radius in pixels is
        # known, and how obliquely it is seen; its surfaces are told apart where the depth
        # jumps
        skin = depth_gate(depth, depth_range)
        if excluded is not None:
            skin &= ~excluded
        radius_map, squash = _radius_and_squash(depth, fx, skin, pattern)
        filled_skin, filled, neck_px = skin, depth, 0.0
        if skin.any() and pattern.module_outline is not None:
            # a shiny board saturates the depth camera and leaves a hole of its own shape
            side_px = fx * module_side_m(pattern) / float(np.median(depth[skin]))
            filled_skin, filled = skin_holes_filled(depth, skin, side_px)
            # skin holds whole modules: a neck narrower than a module's inscribed circle
            # seen at 60 degrees (half its width) joins two surfaces, not one
            neck_px = side_px / np.sqrt(3) / 2
        surfaces = skin_surfaces(filled, filled_skin, neck_px)
    found = find_pads(color, pattern, radius_px, radius_map=radius_map, squash=squash)
    if pattern.module_outline is not None and len(pattern.module_outline) == 3:
        pitch = radius_map if radius_map is not None else radius_px
        if pitch is None and len(found):
            pitch = found.radius_px
        if filled_skin is not None and filled_skin.sum() > skin.sum():
            # the boards are looked for in the skin's holes too, at the depth around them
            # (the pads on the depth measured)
            skin = filled_skin
            pitch, squash = _radius_and_squash(filled, fx, skin, pattern)
        if pitch is not None:
            found = with_outlined_modules(
                color,
                found,
                pattern,
                np.asarray(pitch) / pattern.radius_pitches,
                skin,
                squash,
            )
    told = surfaces is not None and pattern.module_pads is not None
    skin_seen, busiest = (False if told else None), None
    if told and len(found):
        keep, skin_seen, at = _on_skin_surfaces(found.uv, surfaces, pattern, radius_map)
        if not skin_seen and (at > 0).any():
            busiest = surfaces == np.bincount(at[at > 0]).argmax()
        found = found.select(keep)
    return found, skin_seen, busiest


def on_skin_surfaces(uv, surfaces, pattern, radius_map) -> np.ndarray:
    """(N,) bool: the pads ``uv`` (N, 2) pixels kept, those on the depth's surfaces
    (``surfaces`` (H, W) int, ``filters.skin_surfaces``) that hold ``SKIN_MODULES``
    modules' worth of pads on modules they fill, all places but one
    (``module_fit.module_support``; a board's places fill it), ``SKIN_FILLED_SHARE`` of
    its pads or more, and those on no labelled surface. A ball or a box at the skin's depth,
    textured like pads, stands apart in depth. Where no surface holds as many, all stay."""
    return _on_skin_surfaces(uv, surfaces, pattern, radius_map)[0]


def _on_skin_surfaces(uv, surfaces, pattern, radius_map):
    """``on_skin_surfaces``' pads kept (N,) bool, whether a surface held them as skin does,
    and the surface each pad lies on (N,) int (``filters.surface_at``; 0 where none is, or
    where no pad radius is known)."""
    from skincal.detect.filters import surface_at
    from skincal.detect.module_fit import module_support

    if not (radius_map > 0).any():
        return np.ones(len(uv), bool), False, np.zeros(len(uv), np.int32)
    pitch = float(np.median(radius_map[radius_map > 0])) / pattern.radius_pitches
    filled = module_support(uv, pitch, pattern.module_pads) >= len(pattern.module_pads) - 1
    at = surface_at(surfaces, uv, pitch)
    counts = np.bincount(at[filled], minlength=int(surfaces.max()) + 1)
    counts[0] = 0
    share = counts / np.maximum(np.bincount(at, minlength=len(counts)), 1)
    skin = np.flatnonzero(
        (counts >= SKIN_MODULES * (len(pattern.module_pads) - 1)) & (share >= SKIN_FILLED_SHARE)
    )
    if not len(skin):
        return np.ones(len(uv), bool), False, at
    return (at == 0) | np.isin(at, skin), True, at


def _radius_and_squash(depth, fx, skin, pattern):
    """(H, W) float64 the pad radius in pixels over ``skin`` (0 elsewhere) and (H, W, 3)
    the skin's foreshortening (``detect.foreshortening.shape_from_depth``), from ``depth``
    (H, W) metres and the focal length ``fx`` pixels."""
    from skincal.detect.foreshortening import shape_from_depth

    radius_map = np.where(skin, fx * pattern.radius_m / np.where(skin, depth, 1.0), 0.0)
    if not skin.any():
        return radius_map, None
    return radius_map, shape_from_depth(depth, fx, skin, float(np.median(radius_map[skin])))


def module_side_m(pattern) -> float:
    """The longest side of ``pattern``'s board outline, metres."""
    corners = np.asarray(pattern.module_outline, float) * pattern.pitch_m
    return float(np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1)))


def with_outlined_modules(color, found, pattern, pitch_px, mask=None, squash=None):
    """``found`` (``PadCandidates``) with the pads of the module boards seen by their
    outline (``detect.module_outline``) put in, the found pads inside a board but on none of
    its places dropped, and, where boards tile, the groups of pads ``FAR_PITCHES`` from them;
    ``pitch_px`` the pad pitch in pixels, an (H, W) map from the depth (boards of that size
    trusted) or a number (a photo: boards must hold pads found); ``mask`` (H, W) bool where
    boards may lie, ``squash`` the skin's foreshortening (``detect.foreshortening``)."""
    from dataclasses import replace

    from skincal.detect.module_outline import (
        board_inset,
        outlined_modules,
        pads_with_outlined,
        tiled,
    )

    if pattern.module_pads is None:
        return found
    boards = outlined_modules(color, pattern.module_outline, pitch_px, mask, squash)
    if not len(boards):
        return found
    pitch_map = pitch_px if np.ndim(pitch_px) == 2 else None
    inset = board_inset(boards, pattern.module_pads, found.uv, pitch_map)
    # without depth the board's size is the pads' hint and nothing confines the search to
    # the skin: a board must then hold pads found (a photo's pads show where its boards do)
    pads_show = pitch_map is None
    kept, _, added, boards = pads_with_outlined(
        found.uv, boards, pattern.module_outline, pattern.module_pads, inset, pads_show
    )
    # the boards that held to the pads found
    tiling = boards.select(tiled(boards, pattern.module_outline))
    if len(tiling):
        # where the skin's tiling shows, its pads lie on its boards or near them: a linked
        # group of pads that comes no nearer the tiling than a few modules is clutter of the
        # skin's size (a mottled box), not skin whose boards hide
        places = tiling.placed(pattern.module_pads).reshape(-1, 2)
        pitch = float(np.median(np.linalg.svd(tiling.affine[:, :, :2], compute_uv=False)[:, 0]))
        kept = kept[_near_groups(found.uv[kept], places, pitch)]
    base = found.select(kept)
    extra = len(added)
    return replace(
        base,
        uv=np.vstack([base.uv, added]),
        votes=np.r_[base.votes, np.zeros(extra)],
        # a pad placed by its board passed the board's tests, not a pad's: full score, as
        # the thermal pads the modules place
        likeness=np.r_[base.likeness, np.ones(extra)],
        triangles=np.r_[base.triangles, np.zeros(extra, int)],
    )


def _near_groups(uv: np.ndarray, places: np.ndarray, pitch_px: float) -> np.ndarray:
    """(N,) bool: the pads ``uv`` (N, 2) of linked groups (``pattern.linked_groups``) one of
    whose pads lies within ``FAR_PITCHES`` of ``places`` (M, 2) pixels."""
    from scipy.spatial import cKDTree

    from skincal.detect.pattern import linked_groups

    if not len(uv) or not len(places):
        return np.ones(len(uv), bool)
    labels = linked_groups(uv, pitch_px)
    near = cKDTree(places).query(uv)[0] < FAR_PITCHES * pitch_px
    return np.isin(labels, labels[near])


class PatternDetector:
    """The geometry stage with a detector's call shape (``detect(color, depth, fx)``), for
    ``calibrate``: pads of ``pattern`` sized by ``pad_px``, the depth, or a search."""

    def __init__(self, pattern, pad_px: float | None = None):
        self.pattern = pattern
        self.pad_px = pad_px

    def detect(self, color, depth=None, fx=None):
        return pattern_detections(color, depth, fx, self.pattern, self.pad_px)
