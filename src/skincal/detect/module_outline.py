"""Modules found by their board's outline: a triangle of the pattern's size whose three edges
show one colour step, of any colour.

Where the pads are too small or too faint to see (a gold flexible board whose pads are
outlined by a ring a fraction of a pixel wide; pads under a coating), the board they are
printed on still shows: along its whole outline it differs from the shell between modules.
The outline and the pads are one print (``PadPattern.module_outline`` and ``module_pads``, in
the same frame), so the outline placed in the image places every pad.

1. **Coarse** (``coarse_outlines``): at a working pitch of ``WORKING_PITCH_PX``, on each of
   the image's three main colour axes (``edge_colours``), every pixel and turn is scored by
   its three edges' steps, each the mean gradient across the middle half of the edge, the
   edge free to lie a range of distances from the centre (``edge_map``: foreshortening, the
   pitch's spread). The score is the weakest edge's step, in units of the noise of such a
   mean: a straight edge of the shell gives one strong edge, not three.
2. **Refined** (``refined_outline``): in the capture's own pixels each edge is located along
   its normals, a line fitted through the points; the three lines' corners give the board's
   affine map (a board seen obliquely is a squashed triangle).
3. **Kept** (``outlined_modules``): boards whose three edges each step out of the noise all
   along (``edge_evidence``), whose colour step is the capture's typical board's (the boards
   of one skin are one print on one shell; a hole between boards steps the other way), and
   which have another board beside them (the skin's boards tile it).
4. **Grown** (``_grown``): each board kept, turned half round about the middle of each of
   its edges, is its neighbour's first guess where no board is, refined and kept as in 2
   and 3 (a board seen beyond about 45 degrees lies outside the coarse range of distances).
   ``pads_with_outlined`` then merges the boards' places with the pads found.

No colour is assumed: the step's colour is measured, and compared only with the capture's
own boards.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.detect.module_fit import ON_PLACE_PITCHES
from skincal.errors import SkincalError
from skincal.validate import check_rgb

# The coarse search runs where the pad pitch is this many pixels: a module's side is then
# about 26 px, its edges long enough to average the noise, and a frame of 1280x720 with
# pitches of 12 px is read at a quarter of its pixels
WORKING_PITCH_PX = 6.0
# Turns searched: an edge turned by half a step moves its ends by 0.8 px at the working
# pitch, within the gradient's smoothing
ANGLE_STEP_DEG = 6.0
# Smoothing before the gradients, in working pixels: about the width of the step a board's
# edge makes once the sensor's blur and the resampling are in
COARSE_BLUR_PX = 1.0
# The coarse search takes each edge anywhere from this low to this high a share of the
# template's distance from the centre: a board seen at up to 45 degrees (cos 0.7) or up to a
# quarter larger than the depth says (the skin's thickness, a depth scale off, a size step)
EDGE_RANGE = (0.7, 1.25)
# Template sizes, in steps of this ratio, where the pitch varies over the skin (a part seen
# from nearer at one end): within ``EDGE_RANGE``, a board 16 % off its template's size is
# still found
SIZE_STEP = 1.35
# A coarse candidate's weakest edge must stand this many noise deviations above zero: a mean
# of noise alone does so for about one placement in a thousand, of which the refinement and
# the colour test keep few
COARSE_SNR = 3.0
# A kept board's three edges each stand this far out of the noise once refined
MIN_EDGE_SNR = 4.0
# ... and steps by more than one point's noise at this share of its points: three quarters
# of the way along, as a board's edge does even at that contrast (its points then step by 2
# deviations or more), where a few blobs of texture on an edge give a strong mean (the twin's
# mottled boxes: 0.5-0.7)
MIN_EDGE_SHARE = 0.75
# Boards whose weakest edge stands this far out set the capture's typical colour step
STRONG_SNR = 8.0
# A board's colour step and the capture's typical one: within this angle (RGB). The steps of
# one print on one shell differ by up to 60 degrees under a highlight or where the thin strip
# of shell between boards mixes into the edge (the twin's gold boards: 3-59), where a hole
# between boards steps the other way (180) and clutter of another colour anywhere
MAX_STEP_ANGLE_DEG = 60.0
# Edges are looked for this share of a pitch either side of where the coarse turn put them,
# then of where the last pass did: the coarse edge may lie anywhere in its range of
# distances (``EDGE_RANGE`` of 1.24 pitches), the refined ones within a pixel
SEARCH_PITCHES = (0.65, 0.25, 0.12)
# A refined board whose centre moved more than this share of a pitch from its coarse place, or
# whose size left the foreshortening's range, was pulled onto another structure
MAX_SHIFT_PITCHES = 0.6
MIN_SQUASH = 0.35  # cos 70 degrees
MAX_STRETCH = 1.35  # the coarse search's range of distances, and some
# A board has a neighbour: the skin's boards tile it, each beside another turned half round
# with its centre two inradii and a gap away (2.7 pitches for the iCub triangle), or corner
# to corner four inradii away (5 pitches: its edge neighbours not seen), here up to this
# many inradii; a lone triangle is a blob of clutter that happens to have three edges (the
# twin's textured boxes)
NEIGHBOUR_INRADII = 4.4
# A found pad stands on a board's place within this share of a pitch (an outline placed by
# its corners predicts the places to a tenth of a pitch or so), and a board's map fitted to
# its found pads must put them within this rms of their places (pads are centred to a few
# hundredths of a pitch)
PLACE_REACH_PITCHES = 0.35
FIT_RMS_PITCHES = 0.12
# The places of an outlined board and the pads found on them: the outline predicts them to
# about 0.06 pitch (0.8 px at 13 px), a pad is centred to 0.05; a board whose places lie a
# fifth of a pitch from its pads (median) is placed off them
OFF_PLACE_PITCHES = 0.2
# A board's map is fitted to its found pads where it holds this many: six of the ten places
# span the board, three would extrapolate to its far corner
MIN_FIT_PADS = 6
# Boards joined by neighbours in groups of this many show the skin's tiling: only then are
# pads away from all boards taken for clutter (``pattern_detector.with_outlined_modules``)
MIN_TILING = 3
# Two boards whose centres lie closer than this share of a pitch are one (modules' centres
# lie 2.9 pitches apart or more)
SAME_BOARD_PITCHES = 1.2
# A pad found outside the boards this share of a pitch or less from two boards' outlines
# lies on the strip of shell between them, where no pad is: the strip is 0.3-0.5 pitch wide
# on iCub (module centres 18-19.5 mm apart, two inradii 16.2 mm), and a board's pads stand
# 0.36 pitch inside its outline, a neighbour's 0.36 pitch beyond the strip
GAP_PITCHES = 0.3


@dataclass(frozen=True)
class OutlinedModules:
    """Boards found by their outline: ``affine`` (N, 2, 3) float64, the map from the pattern's
    frame (pitches; ``PadPattern.module_outline``) to pixels, ``[u, v] = A @ [x, y, 1]``;
    ``step`` (N, 3) float64 the board's colour step at its outline (outside less inside, RGB
    levels per pixel of gradient); ``snr`` (N,) float64 its weakest edge's step in noise
    deviations."""

    affine: np.ndarray
    step: np.ndarray
    snr: np.ndarray

    @classmethod
    def empty(cls) -> OutlinedModules:
        return cls(np.zeros((0, 2, 3)), np.zeros((0, 3)), np.zeros(0))

    def __len__(self) -> int:
        return len(self.affine)

    def placed(self, points: np.ndarray) -> np.ndarray:
        """(N, K, 2) float64 pixels: ``points`` (K, 2) of the pattern's frame (pitches) on
        every board."""
        points = np.asarray(points, float).reshape(-1, 2)
        homogeneous = np.c_[points, np.ones(len(points))]
        return np.einsum("nij,kj->nki", self.affine, homogeneous)

    def select(self, keep: np.ndarray) -> OutlinedModules:
        return OutlinedModules(self.affine[keep], self.step[keep], self.snr[keep])


def _noise_sigma(gradient: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    """(C,) float64: the noise deviation of one gradient component per channel, from the
    median absolute gradient (edges are few among the skin's pixels, so they barely move it);
    ``gradient`` (H, W, C)."""
    values = (
        gradient[mask]
        if mask is not None and mask.any()
        else gradient.reshape(-1, gradient.shape[-1])
    )
    return np.maximum(1.4826 * np.median(np.abs(values), axis=0), 1e-6)


def _gradients(image: np.ndarray, blur_px: float) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, C) float32 each: the x and y gradient of ``image`` (H, W, C) float32 after a
    Gaussian of ``blur_px``, per pixel."""
    import cv2

    smooth = cv2.GaussianBlur(image, (0, 0), blur_px)
    gx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3) / 8
    gy = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3) / 8
    return gx.reshape(image.shape), gy.reshape(image.shape)


def _edge_normals(vertices: np.ndarray) -> np.ndarray:
    """(3, 2): the outward unit normal of each edge ``k`` (``vertices[k]`` to ``[k + 1]``) of
    a triangle (3, 2)."""
    direction = np.roll(vertices, -1, axis=0) - vertices
    normal = np.stack([direction[:, 1], -direction[:, 0]], 1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    middle = (vertices + np.roll(vertices, -1, axis=0)) / 2 - vertices.mean(0)
    return normal * np.sign(np.sum(normal * middle, axis=1))[:, None]


def _rotated(image: np.ndarray, angle: float, shape: tuple[int, int]):
    """``image`` (H, W) turned by ``angle`` radians about its centre onto a canvas of
    ``shape`` (h, w) whose centre is the image's: a direction at ``angle`` becomes +x. And the
    2x3 map from the canvas back to the image's pixels (for ``cv2.WARP_INVERSE_MAP``)."""
    import cv2

    h, w = image.shape[:2]
    c, s = np.cos(angle), np.sin(angle)
    # canvas = R(-angle) (image - image centre) + canvas centre
    to_canvas = np.array([[c, s, 0.0], [-s, c, 0.0]])
    image_centre = np.array([(w - 1) / 2, (h - 1) / 2])
    canvas_centre = np.array([(shape[1] - 1) / 2, (shape[0] - 1) / 2])
    to_canvas[:, 2] = canvas_centre - to_canvas[:, :2] @ image_centre
    turned = cv2.warpAffine(
        image,
        to_canvas,
        (shape[1], shape[0]),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    return turned, to_canvas


def edge_map(
    gx: np.ndarray,
    gy: np.ndarray,
    normal_angle: float,
    inradius_px: tuple[float, float],
    length_px: float,
) -> np.ndarray:
    """(2, H, W, C) float32: at each pixel, the strongest mean gradient (first) and the
    strongest negated one (second) of the channels whose gradients are ``gx``, ``gy`` (H, W,
    C), across an edge segment of ``length_px`` whose normal points along ``normal_angle``
    (radians), centred between ``inradius_px`` (low, high) pixels from the pixel along it:
    the edge of a board centred at the pixel, whatever its foreshortening and size within
    that range (the refinement then finds where)."""
    import cv2

    h, w, channels = gx.shape
    side = int(np.ceil(np.hypot(h, w))) + 2
    low, high = inradius_px
    window = np.ones((1, max(1, int(round(high - low)) + 1)), np.uint8)
    box = max(1, int(round(length_px)))
    across = gx * np.cos(normal_angle) + gy * np.sin(normal_angle)
    turned, to_canvas = _rotated(across, normal_angle, (side, side))
    # the mean along the edge (canvas y), then the strongest over the offsets along the
    # normal (canvas +x) from low to high: a window [x, x + width) moved by low
    along = cv2.blur(turned, (1, box), borderType=cv2.BORDER_CONSTANT)
    back = to_canvas.copy()
    back[:, 2] += np.array([low, 0.0])
    out = np.empty((2, h, w, channels), np.float32)
    for sign, strongest in enumerate(
        (cv2.dilate(along, window, anchor=(0, 0)), -cv2.erode(along, window, anchor=(0, 0)))
    ):
        out[sign] = cv2.warpAffine(
            strongest,
            back,
            (w, h),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
        ).reshape(h, w, channels)
    return out


def coarse_outlines(
    channels: np.ndarray,
    outline: np.ndarray,
    pitch_px: float,
    noise: np.ndarray,
    mask: np.ndarray | None = None,
    tolerance: tuple[float, float] = EDGE_RANGE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Candidate boards of outline ``outline`` (3, 2) pitches (an equilateral triangle about
    its origin) in ``channels`` (H, W, C) float32 (the image along colour axes, smoothed)
    whose pad pitch is about ``pitch_px`` pixels: (N, 2) float64 centres (pixels), (N,)
    float64 turns (radians), (N,) float64 scores (the weakest edge's step in deviations of
    ``noise`` (C,), the noise of one pixel's gradient per channel), on the channel and side
    where it is strongest. Each edge may lie ``tolerance`` (low, high) times its distance
    from the centre (foreshortening, the pitch's spread). ``mask`` (H, W) bool confines the
    centres. Nothing found: empty arrays."""
    import cv2

    gx = (cv2.Sobel(channels, cv2.CV_32F, 1, 0, ksize=3) / 8).reshape(channels.shape)
    gy = (cv2.Sobel(channels, cv2.CV_32F, 0, 1, ksize=3) / 8).reshape(channels.shape)
    vertices = np.asarray(outline, float) * pitch_px
    normal = _edge_normals(vertices)[0]
    inradius = float(abs(np.dot(vertices[0], normal)))
    length = float(np.linalg.norm(vertices[1] - vertices[0]))
    base = np.arctan2(normal[1], normal[0])
    reach = (tolerance[0] * inradius, tolerance[1] * inradius)
    effective = max(1.0, 0.5 * length / (2 * COARSE_BLUR_PX))
    unit_noise = (np.asarray(noise, np.float32) / np.sqrt(effective)).reshape(1, 1, 1, -1)
    turns = np.deg2rad(np.arange(0.0, 120.0, ANGLE_STEP_DEG))
    count = channels.shape[2]
    best = np.full((count, *channels.shape[:2]), -np.inf, np.float32)
    best_turn = np.zeros_like(best)
    for turn in turns:
        # the middle half of each edge: a foreshortened board's corners move, its edges'
        # middles stay near the template's; boards lighter or darker along a channel
        edges = [
            edge_map(gx, gy, base + turn + third * 2 * np.pi / 3, reach, 0.5 * length)
            for third in range(3)
        ]
        weakest = np.minimum(np.minimum(edges[0], edges[1]), edges[2]) / unit_noise
        score = np.moveaxis(weakest.max(axis=0), -1, 0)
        better = score > best
        best[better] = score[better]
        best_turn[better] = turn
    if mask is not None:
        best[:, ~mask] = -np.inf
    # each channel's own peaks: a board steps along one colour axis at least, and a
    # neighbouring board's stronger step on another axis must not hide it
    reach_px = max(1, int(round(SAME_BOARD_PITCHES * pitch_px / 2)))
    kernel = np.ones((2 * reach_px + 1,) * 2, np.uint8)
    found = []
    for c in range(count):
        # the edges' free distance makes the score flat over the centres that keep all three
        # in reach: its middle, where a smoothing of the plateau peaks, is the board's
        plateau = cv2.GaussianBlur(np.maximum(best[c], 0), (0, 0), 0.3 * inradius)
        peaks = (plateau >= cv2.dilate(plateau, kernel)) & (best[c] >= COARSE_SNR)
        rows, cols = np.nonzero(peaks)
        found.append(
            (np.stack([cols, rows], 1).astype(float), best_turn[c, rows, cols], best[c, rows, cols])
        )
    centres = np.vstack([f[0] for f in found])
    return (
        centres,
        np.concatenate([f[1] for f in found]).astype(float),
        np.concatenate([f[2] for f in found]).astype(float),
    )


def _sampled(gx, gy, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The gradients (M, C) each at ``points`` (M, 2) pixels, bilinear."""
    import cv2

    map_x = points[:, 0].astype(np.float32).reshape(-1, 1)
    map_y = points[:, 1].astype(np.float32).reshape(-1, 1)
    out = []
    for g in (gx, gy):
        sampled = cv2.remap(g, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        out.append(sampled.reshape(len(points), -1))
    return out[0], out[1]


def _edge_line(gx, gy, start, end, normal, step_unit, reach_px, sigma_point):
    """The line (point (2,), unit direction (2,)) through the edge ``start``-``end`` located
    along ``normal`` within ``reach_px`` where the gradient across it, along ``step_unit``
    (C,), peaks; None where fewer than 4 of its points stand out of ``sigma_point``."""
    t = np.linspace(0.15, 0.85, 12)
    along = start[None] + t[:, None] * (end - start)[None]
    offsets = np.arange(-reach_px, reach_px + 1e-9, 0.5)
    points = along[:, None] + offsets[None, :, None] * normal[None, None]
    sx, sy = _sampled(gx, gy, points.reshape(-1, 2))
    across = (sx * normal[0] + sy * normal[1]) @ step_unit
    profile = across.reshape(len(t), len(offsets))
    peak = np.argmax(profile, axis=1)
    strong = (profile[np.arange(len(t)), peak] > 2 * sigma_point) & (peak > 0)
    strong &= peak < len(offsets) - 1
    if strong.sum() < 4:
        return None
    rows = np.nonzero(strong)[0]
    left, mid, right = (profile[rows, peak[rows] + d] for d in (-1, 0, 1))
    curve = left - 2 * mid + right
    fraction = np.where(curve < 0, 0.5 * (left - right) / np.where(curve < 0, curve, -1), 0.0)
    shift = offsets[peak[rows]] + np.clip(fraction, -0.5, 0.5) * 0.5
    located = along[rows] + shift[:, None] * normal[None]
    centre = located.mean(0)
    _, _, vt = np.linalg.svd(located - centre)
    return centre, vt[0]


def _corner(line_a, line_b) -> np.ndarray | None:
    (pa, da), (pb, db) = line_a, line_b
    matrix = np.array([da, -db]).T
    if abs(np.linalg.det(matrix)) < 1e-6:
        return None
    s, _ = np.linalg.solve(matrix, pb - pa)
    return pa + s * da


def refined_outline(gx, gy, vertices, step_unit, pitch_px, sigma_point) -> np.ndarray | None:
    """(3, 2) float64: the corners of the board whose outline first guess is ``vertices`` (3,
    2) pixels, each edge located across its normals (``_edge_line``) in the gradients ``gx``,
    ``gy`` (H, W, C), the three lines intersected; None where an edge is not found."""
    for share in SEARCH_PITCHES:
        normals = _edge_normals(vertices)
        lines = []
        for k in range(3):
            line = _edge_line(
                gx,
                gy,
                vertices[k],
                vertices[(k + 1) % 3],
                normals[k],
                step_unit,
                share * pitch_px,
                sigma_point,
            )
            if line is None:
                return None
            lines.append(line)
        corners = [_corner(lines[(k + 2) % 3], lines[k]) for k in range(3)]
        if any(c is None for c in corners):
            return None
        vertices = np.array(corners)
    return vertices


def edge_evidence(gx, gy, vertices, step_unit, sigma_point, blur_px):
    """Each edge of the triangle ``vertices`` (3, 2) pixels, from the gradient across it along
    ``step_unit`` (C,) at its points: (3,) float64 its mean, in deviations of such a mean of
    noise, and (3,) float64 the share of its points where it exceeds ``sigma_point``, one
    point's noise (a board's edge steps all along; a blob of texture gives a strong mean
    from a few points)."""
    normals = _edge_normals(vertices)
    out, share = np.zeros(3), np.zeros(3)
    for k in range(3):
        start, end = vertices[k], vertices[(k + 1) % 3]
        length = float(np.linalg.norm(end - start))
        t = np.linspace(0.1, 0.9, max(4, int(length)))
        across = _across_edge(gx, gy, start, end, normals[k], t) @ step_unit
        effective = max(1.0, 0.8 * length / (2 * blur_px))
        out[k] = float(np.mean(across)) / (sigma_point / np.sqrt(effective))
        share[k] = float(np.mean(across > sigma_point))
    return out, share


def _affine(outline: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(2, 3): the affine map taking the outline's corners (3, 2) pitches, moved so that their
    centroid is the pattern frame's origin (the module's centre), to ``corners`` (3, 2)
    pixels. A triangle's corners do not tell which is which; where the outline's centroid is
    not the centre of the pads (the iCub triangle's lies 0.026 pitch from its centre pad),
    each way round would put the pads up to 0.045 pitch elsewhere, centred all put them the
    same 0.026 off."""
    source = np.c_[outline - outline.mean(axis=0), np.ones(3)]
    return np.linalg.solve(source, corners).T


def _plausible(affine: np.ndarray, pitch_px: float) -> bool:
    """A board's map is a pitch of skin seen at most as obliquely as ``MIN_SQUASH``: its
    larger stretch within ``MAX_STRETCH`` of ``pitch_px``, its smaller no less than
    ``MIN_SQUASH`` of that."""
    stretch = np.linalg.svd(affine[:, :2], compute_uv=False) / pitch_px
    return bool(1 / MAX_STRETCH <= stretch[0] <= MAX_STRETCH and stretch[1] >= MIN_SQUASH)


def edge_colours(color: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(3, 3) float64: unit RGB directions (rows), the colours that change most across the
    edges of ``color`` (H, W, 3) within ``mask``, most first (the eigenvectors of the colour
    structure tensor summed over the pixels). On skin the step between boards and shell is
    often not the first: the shell's outline against the room is brighter."""
    image = np.ascontiguousarray(color, np.float32)
    gx, gy = _gradients(image, COARSE_BLUR_PX)
    gx = gx[mask] if mask is not None else gx.reshape(-1, 3)
    gy = gy[mask] if mask is not None else gy.reshape(-1, 3)
    tensor = gx.T.astype(np.float64) @ gx + gy.T.astype(np.float64) @ gy
    _, vectors = np.linalg.eigh(tensor)
    return vectors[:, ::-1].T


def outlined_modules(
    color: np.ndarray,
    outline: np.ndarray,
    pitch_px: float | np.ndarray,
    mask: np.ndarray | None = None,
    squash: np.ndarray | None = None,
) -> OutlinedModules:
    """The module boards of outline ``outline`` (3, 2) float64, pitches (a triangle; the
    pattern's frame) in ``color`` (H, W, 3) uint8 RGB: ``pitch_px`` the pad pitch in pixels,
    a number or (H, W) float per pixel (from depth; 0 off the skin), ``mask`` (H, W) bool
    where boards may lie, ``squash`` (H, W, 3) how skin is foreshortened at each pixel
    (``detect.foreshortening``), if known. Nothing found: an empty result."""
    import cv2

    from skincal.detect.scale import from_resampled, resampled, resampled_depth

    check_rgb(color, error=SkincalError)
    outline = np.asarray(outline, float)
    if outline.shape != (3, 2):
        return OutlinedModules.empty()
    pitch_map = np.broadcast_to(np.asarray(pitch_px, np.float32), color.shape[:2])
    valid = np.isfinite(pitch_map) & (pitch_map > 0)
    if mask is not None:
        valid = valid & mask
    if valid.sum() < 10:
        return OutlinedModules.empty()
    pitches = pitch_map[valid]
    median = float(np.median(pitches))
    scale = min(1.0, WORKING_PITCH_PX / median)
    # only where boards may be, and a board's size about it
    margin = int(np.ceil(3 * float(pitches.max())))
    rows, cols = np.nonzero(valid)
    top, left = max(rows.min() - margin, 0), max(cols.min() - margin, 0)
    window = np.s_[top : rows.max() + margin + 1, left : cols.max() + margin + 1]
    color_w = resampled(color[window], scale).astype(np.float32)
    valid_w = resampled_depth(valid[window].astype(np.uint8), color_w.shape[:2]) > 0
    pitch_w = resampled_depth(
        np.where(valid, pitch_map, 0)[window].astype(np.float32), color_w.shape[:2]
    )
    axes = edge_colours(color_w, valid_w)
    channels = cv2.GaussianBlur(
        np.ascontiguousarray(color_w @ axes.T, np.float32), (0, 0), COARSE_BLUR_PX
    )
    noise = _noise_sigma(
        (cv2.Sobel(channels, cv2.CV_32F, 1, 0, ksize=3) / 8).reshape(channels.shape), valid_w
    )
    # as few sizes as cover the skin's pitches, each within half a step of its pixels'
    low, high = np.percentile(pitches, [5, 95])
    count = max(1, int(np.ceil(np.log(high / low) / np.log(SIZE_STEP) - 1e-9)))
    steps = np.log(high / low) / count if count > 1 else np.log(SIZE_STEP)
    sizes = low * np.exp(steps * (np.arange(count) + 0.5)) if count > 1 else np.array([median])
    centres, turns, sizes_of = [], [], []
    offset = np.array([left, top], float)
    for size in sizes:
        # each size searched where the skin's pitch is nearest it
        near = valid_w
        if len(sizes) > 1:
            near = near & (np.abs(np.log(np.maximum(pitch_w, 1e-6) / size)) <= steps / 2 + 1e-6)
        if not near.any():
            continue
        # a board steps along one colour axis at least; the refinement takes its colour
        c, t, _ = coarse_outlines(channels, outline, size * scale, noise, near)
        centres.append(from_resampled(c, scale) + offset)
        turns.append(t)
        sizes_of.append(np.full(len(t), size))
    if not centres or not sum(len(t) for t in turns):
        return OutlinedModules.empty()
    centres, turns, sizes_of = np.vstack(centres), np.concatenate(turns), np.concatenate(sizes_of)
    return _refined_and_kept(color, outline, centres, turns, sizes_of, pitch_map, mask, squash)


def _refined_and_kept(
    color, outline, centres, turns, sizes, pitch_map, mask, squash=None
) -> OutlinedModules:
    """Stages 2 and 3 of the module docstring, in the capture's own pixels, then the boards'
    unseen edge neighbours (``_grown``)."""
    from skincal.detect.foreshortening import ellipse_points, shape_at

    blur = max(0.7, 0.08 * float(np.median(sizes)))
    image = np.ascontiguousarray(color, np.float32)
    gx, gy = _gradients(image, blur)
    sigma = _noise_sigma(gx, mask)
    affines, steps, snrs = [], [], []
    for centre, turn, size in zip(centres, turns, sizes, strict=True):
        c, s = np.cos(turn), np.sin(turn)
        vertices = (outline * size) @ np.array([[c, -s], [s, c]]).T
        if squash is not None:
            # the board as the skin's foreshortening there squashes it
            vertices = ellipse_points(shape_at(squash, centre[None]), vertices)[0]
        vertices = centre[None] + vertices
        # the board's colour step: the mean gradient across its edges, outward
        step = _outward_step(gx, gy, vertices)
        if not np.linalg.norm(step) > 0:
            continue
        board = _board_from_guess(gx, gy, outline, vertices, step, size, sigma, blur)
        if board is not None:
            affines.append(board[0])
            steps.append(step / 3)
            snrs.append(board[1])
    if not affines:
        return OutlinedModules.empty()
    found = OutlinedModules(np.array(affines), np.array(steps), np.array(snrs))
    found = _with_neighbours(_one_print(_apart(found, pitch_map)), outline)
    return _grown(found, gx, gy, outline, pitch_map, mask, sigma, blur)


def _across_edge(gx, gy, start, end, normal, t: np.ndarray) -> np.ndarray:
    """(M, C) float32: the gradient along ``normal`` (2,) at the points ``t`` (M,) of the
    way from ``start`` (2,) to ``end`` (2,) pixels."""
    points = start[None] + np.asarray(t, float)[:, None] * (end - start)[None]
    sx, sy = _sampled(gx, gy, points)
    return sx * normal[0] + sy * normal[1]


def _outward_step(gx, gy, vertices: np.ndarray) -> np.ndarray:
    """(C,) float64: the gradient across the edges of the triangle ``vertices`` (3, 2)
    pixels, outward, summed over its three edges' means (their middle 70 %)."""
    normals = _edge_normals(vertices)
    t = np.linspace(0.15, 0.85, 12)
    step = np.zeros(gx.shape[-1])
    for k in range(3):
        step += _across_edge(gx, gy, vertices[k], vertices[(k + 1) % 3], normals[k], t).mean(0)
    return step


def _board_from_guess(gx, gy, outline, vertices, step, size, sigma, blur):
    """The board whose first guess is the triangle ``vertices`` (3, 2) pixels, refined
    (``refined_outline``) along the colour step ``step`` (C,), of pitch ``size`` pixels:
    (its affine map (2, 3), its weakest edge's snr), or None where it is not found, moved
    more than ``MAX_SHIFT_PITCHES``, not a pitch of skin (``_plausible``) or its edges do
    not step all along (``edge_evidence``); ``sigma`` (C,) one gradient's noise."""
    unit = step / np.linalg.norm(step)
    sigma_point = float(np.sqrt(np.sum((unit * sigma) ** 2)))
    corners = refined_outline(gx, gy, vertices, unit, size, sigma_point)
    if corners is None:
        return None
    affine = _affine(outline, corners)
    moved = np.linalg.norm(affine[:, 2] - vertices.mean(axis=0)) / size
    if moved > MAX_SHIFT_PITCHES or not _plausible(affine, size):
        return None
    snr, share = edge_evidence(gx, gy, corners, unit, sigma_point, blur)
    if snr.min() < MIN_EDGE_SNR or share.min() < MIN_EDGE_SHARE:
        return None
    return affine, float(snr.min())


def grown_boards(
    color: np.ndarray,
    boards: OutlinedModules,
    outline: np.ndarray,
    pitch_px: float | np.ndarray,
    mask: np.ndarray | None = None,
) -> OutlinedModules:
    """``boards`` (of ``outline`` (3, 2) pitches) in ``color`` (H, W, 3) uint8 with their
    edge neighbours found from them (``_grown``, as ``outlined_modules`` does after its
    search): ``pitch_px`` the pitch in pixels, a number or (H, W) map (0 off the skin),
    ``mask`` (H, W) bool where boards may lie."""
    check_rgb(color, error=SkincalError)
    pitch_map = np.broadcast_to(np.asarray(pitch_px, np.float32), color.shape[:2])
    if not len(boards):
        return boards
    blur = max(0.7, 0.08 * float(np.median(pitch_map[pitch_map > 0])))
    gx, gy = _gradients(np.ascontiguousarray(color, np.float32), blur)
    sigma = _noise_sigma(gx, mask)
    return _grown(boards, gx, gy, np.asarray(outline, float), pitch_map, mask, sigma, blur)


def _grown(found, gx, gy, outline, pitch_map, mask, sigma, blur) -> OutlinedModules:
    """``found`` with the edge neighbours of its boards that the coarse search missed (a
    board seen more obliquely than its range of distances, at a part's silhouette): each
    board turned half round about the middle of each of its edges, where no board is, is a
    first guess refined and tested as the coarse ones are, along its neighbour's colour
    step (one print); the new boards' neighbours in turn, until none is new (each new board
    lies apart from all before it, so the skin's area bounds the rounds)."""
    h, w = pitch_map.shape
    centred = outline - outline.mean(axis=0)
    boards, parents = found, np.arange(len(found))
    while len(parents):
        typical = _typical_step(boards)
        corners = boards.select(parents).placed(centred)  # (P, 3, 2)
        affines, steps, snrs = [], [], []
        for p, vertices in zip(parents, corners, strict=True):
            for k in range(3):
                middle = (vertices[k] + vertices[(k + 1) % 3]) / 2
                guess = 2 * middle - vertices
                centre = guess.mean(axis=0)
                u, v = int(round(centre[0])), int(round(centre[1]))
                if not (0 <= u < w and 0 <= v < h) or not pitch_map[v, u] > 0:
                    continue
                if mask is not None and not mask[v, u]:
                    continue
                size = float(pitch_map[v, u])
                taken = np.r_[boards.affine[:, :, 2], np.reshape(affines, (-1, 2, 3))[:, :, 2]]
                if np.min(np.linalg.norm(taken - centre, axis=1)) < SAME_BOARD_PITCHES * size:
                    continue
                board = _board_from_guess(gx, gy, outline, guess, boards.step[p], size, sigma, blur)
                if board is None:
                    continue
                step = _outward_step(gx, gy, (board[0] @ np.c_[centred, np.ones(3)].T).T) / 3
                if not _of_print(step[None], typical)[0]:
                    continue
                affines.append(board[0])
                steps.append(step)
                snrs.append(board[1])
        if not affines:
            break
        new = OutlinedModules(np.array(affines), np.array(steps), np.array(snrs))
        new = _apart(new, pitch_map)
        parents = np.arange(len(boards), len(boards) + len(new))
        boards = OutlinedModules(
            np.r_[boards.affine, new.affine],
            np.r_[boards.step, new.step],
            np.r_[boards.snr, new.snr],
        )
    return boards


def _apart(found: OutlinedModules, pitch_map: np.ndarray) -> OutlinedModules:
    """``found`` without boards within ``SAME_BOARD_PITCHES`` of a stronger one."""
    centres = found.affine[:, :, 2]
    h, w = pitch_map.shape
    u = np.clip(np.round(centres[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.round(centres[:, 1]).astype(int), 0, h - 1)
    pitch = np.where(pitch_map[v, u] > 0, pitch_map[v, u], np.median(pitch_map[pitch_map > 0]))
    keep = np.ones(len(found), bool)
    for i in np.argsort(-found.snr):
        if not keep[i]:
            continue
        near = np.linalg.norm(centres - centres[i], axis=1) < SAME_BOARD_PITCHES * pitch[i]
        near[i] = False
        keep &= ~(near & (found.snr <= found.snr[i]))
    return found.select(keep)


def _neighbouring(found: OutlinedModules, outline: np.ndarray) -> np.ndarray:
    """(N, N) bool: which boards of ``found`` lie within ``NEIGHBOUR_INRADII`` of each
    other's inradius (``outline``'s, mapped by each board's larger stretch)."""
    normal = _edge_normals(outline)[0]
    inradius = abs(float(np.dot(outline[0], normal)))
    stretch = np.linalg.svd(found.affine[:, :, :2], compute_uv=False)[:, 0]
    centres = found.affine[:, :, 2]
    gaps = np.linalg.norm(centres[:, None] - centres[None], axis=2)
    np.fill_diagonal(gaps, np.inf)
    return gaps <= NEIGHBOUR_INRADII * inradius * stretch[:, None]


def _with_neighbours(found: OutlinedModules, outline: np.ndarray) -> OutlinedModules:
    """``found`` without the boards that have no other board beside them
    (``_neighbouring``)."""
    if len(found) < 2:
        return found.select(np.zeros(len(found), bool))
    return found.select(_neighbouring(found, outline).any(axis=1))


def tiled(found: OutlinedModules, outline: np.ndarray) -> np.ndarray:
    """(N,) bool: the boards of ``found`` in a group of ``MIN_TILING`` or more joined by
    neighbours (``_neighbouring``): the skin's tiling, seen; two boards side by side may be
    a box's corner and its shadow."""
    from scipy.sparse.csgraph import connected_components

    if len(found) < MIN_TILING:
        return np.zeros(len(found), bool)
    _, labels = connected_components(_neighbouring(found, outline), directed=False)
    sizes = np.bincount(labels)
    return sizes[labels] >= MIN_TILING


def _typical_step(found: OutlinedModules) -> np.ndarray | None:
    """(3,) float64: the unit colour step of the capture's typical board (the median
    direction of the steps of ``found``'s boards above ``STRONG_SNR``); None where none is
    strong."""
    strong = found.snr >= STRONG_SNR
    if not strong.any():
        return None
    units = found.step / np.linalg.norm(found.step, axis=1, keepdims=True)
    typical = np.median(units[strong], axis=0)
    return typical / max(np.linalg.norm(typical), 1e-9)


def _of_print(steps: np.ndarray, typical: np.ndarray | None) -> np.ndarray:
    """(N,) bool: the colour steps ``steps`` (N, 3) within ``MAX_STEP_ANGLE_DEG`` of the
    unit step ``typical`` (3,); none where it is None."""
    if typical is None:
        return np.zeros(len(steps), bool)
    units = steps / np.maximum(np.linalg.norm(steps, axis=1, keepdims=True), 1e-12)
    return units @ typical >= np.cos(np.deg2rad(MAX_STEP_ANGLE_DEG))


def _one_print(found: OutlinedModules) -> OutlinedModules:
    """``found`` whose colour step lies within ``MAX_STEP_ANGLE_DEG`` of the capture's
    typical board's (``_typical_step``); empty where no board is strong."""
    return found.select(_of_print(found.step, _typical_step(found)))


def _in_triangles(uv: np.ndarray, corners: np.ndarray, grown: float) -> np.ndarray:
    """(N,) bool: the points ``uv`` (N, 2) inside any of the triangles ``corners`` (M, 3, 2),
    each grown about its centre by ``grown`` (a share of its size)."""
    if not len(corners) or not len(uv):
        return np.zeros(len(uv), bool)
    centre = corners.mean(axis=1, keepdims=True)
    corners = centre + (corners - centre) * (1 + grown)
    inside = np.zeros(len(uv), bool)
    for tri in corners:
        a, b, c = tri
        matrix = np.array([b - a, c - a]).T
        if abs(np.linalg.det(matrix)) < 1e-9:
            continue
        s, t = np.linalg.solve(matrix, (uv - a).T)
        inside |= (s >= 0) & (t >= 0) & (s + t <= 1)
    return inside


def _near_outlines(uv: np.ndarray, corners: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """(N,) int: for each of ``uv`` (N, 2) pixels, how many of the triangles ``corners`` (B,
    3, 2) pixels have their outline within ``reach`` (B,) pixels of it."""
    import cv2

    count = np.zeros(len(uv), int)
    points = [(float(u), float(v)) for u, v in uv]
    for triangle, limit in zip(corners, reach, strict=True):
        contour = np.asarray(triangle, np.float32).reshape(-1, 1, 2)
        # the signed distance to the outline (inside positive)
        distance = np.abs([cv2.pointPolygonTest(contour, p, True) for p in points])
        count += distance <= limit
    return count


def board_inset(
    outlined: OutlinedModules,
    module_pads: np.ndarray,
    found_uv: np.ndarray,
    pitch_map: np.ndarray | None,
) -> float:
    """How far in a board's edge lies from its layout's outline, as a share of the outline's
    size (0.06: the outline seen 6 % smaller than drawn; the gap a board leaves to the next),
    measured in this capture: from the pads found on boards (the scale about each board's
    origin that puts its places on them, the median over boards holding 6 or more), else from
    the depth (each board's larger stretch against the pitch the depth gives there), else 0."""
    from scipy.spatial import cKDTree

    if not len(outlined):
        return 0.0
    places = outlined.placed(module_pads)
    origins = outlined.affine[:, :, 2]
    stretch = np.linalg.svd(outlined.affine[:, :, :2], compute_uv=False)[:, 0]
    ratios = []
    if len(found_uv) >= 6:
        tree = cKDTree(found_uv)
        for board, origin, pitch in zip(places, origins, stretch, strict=True):
            distance, index = tree.query(board)
            # a generous reach: the inset itself moves the outer places by a tenth of a pitch
            on = distance < 0.4 * pitch
            if on.sum() >= 6:
                predicted, seen = board[on] - origin, found_uv[index[on]] - origin
                ratios.append(float(np.sum(predicted * seen) / np.sum(predicted * predicted)))
    if len(ratios) >= 3:
        return float(1 - 1 / np.median(ratios))
    if pitch_map is not None:
        h, w = pitch_map.shape
        u = np.clip(np.round(origins[:, 0]).astype(int), 0, w - 1)
        v = np.clip(np.round(origins[:, 1]).astype(int), 0, h - 1)
        expected = pitch_map[v, u]
        ok = expected > 0
        if ok.sum() >= 3:
            return float(1 - np.median(stretch[ok] / expected[ok]))
    return 0.0


def on_found_pads(
    boards: OutlinedModules,
    outline: np.ndarray,
    module_pads: np.ndarray,
    found_uv: np.ndarray,
    pads_show: bool = False,
) -> OutlinedModules:
    """``boards`` checked against the found pads ``found_uv`` (N, 2) pixels on their places
    (``module_pads`` (K, 2)), those within ``PLACE_REACH_PITCHES`` of one. A board holding
    ``MIN_FIT_PADS`` or more is mapped by the affine map that fits them best, where it fits
    them within ``FIT_RMS_PITCHES`` (the pads' own centres are surer than the outline's
    corners, and a board on a curved part is not flat). Else a board holding 3 or more
    whose places lie further than ``OFF_PLACE_PITCHES`` from them (median) is dropped: its
    outline was placed off, on a neighbour's edge or a shadow. A board holding fewer stays
    as outlined."""
    from scipy.spatial import cKDTree

    if not len(boards) or len(found_uv) < 3:
        return boards
    tree = cKDTree(found_uv)
    homogeneous = np.c_[module_pads, np.ones(len(module_pads))]
    affine, keep = boards.affine.copy(), np.ones(len(boards), bool)
    corners = boards.placed(outline)
    pitches = np.linalg.svd(boards.affine[:, :, :2], compute_uv=False)[:, 0]
    distances, indices = tree.query(boards.placed(module_pads))
    for b in range(len(boards)):
        pitch, distance, index = pitches[b], distances[b], indices[b]
        on = distance < PLACE_REACH_PITCHES * pitch
        if pads_show and on.sum() < 3:
            keep[b] = False
            continue
        inside = int(_in_triangles(found_uv, corners[b : b + 1], 0.05).sum())
        if inside >= 3 and on.sum() < inside / 2:
            # the pads seen on it are not where its places are
            keep[b] = False
            continue
        if on.sum() < 3:
            continue
        if on.sum() >= MIN_FIT_PADS:
            fit, *_ = np.linalg.lstsq(homogeneous[on], found_uv[index[on]], rcond=None)
            residual = homogeneous[on] @ fit - found_uv[index[on]]
            if np.sqrt(np.mean(np.sum(residual**2, axis=1))) <= FIT_RMS_PITCHES * pitch:
                affine[b] = fit.T
                continue
        keep[b] = np.median(distance[on]) <= OFF_PLACE_PITCHES * pitch
    return OutlinedModules(affine, boards.step, boards.snr).select(keep)


def pads_with_outlined(
    found_uv: np.ndarray,
    outlined: OutlinedModules,
    outline: np.ndarray,
    module_pads: np.ndarray,
    inset: float = 0.0,
    pads_show: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, OutlinedModules]:
    """The pads ``found_uv`` (N, 2) pixels with the boards ``outlined`` (of ``outline`` (3,
    2)) put in: every place of ``module_pads`` (K, 2) on a board (corrected by ``inset``,
    ``board_inset``; checked against the pads found, ``on_found_pads``, ``pads_show`` passed
    on) that holds no found pad within ``ON_PLACE_PITCHES`` gets its predicted place; a found pad
    inside a board but on none of its places is dropped (a via, a print, the gap between
    pads: no pad lies there), and so is one outside the boards on the strip of shell between
    two (``GAP_PITCHES``). Returns the rows of ``found_uv`` kept, (n,) int, which of them
    lie on a board's place, (n,) bool, the places added, (M, 2) float64 pixels, and the
    boards as checked and corrected."""
    from scipy.spatial import cKDTree

    found_uv = np.asarray(found_uv, float).reshape(-1, 2)
    if not len(outlined):
        return (
            np.arange(len(found_uv)),
            np.zeros(len(found_uv), bool),
            np.zeros((0, 2)),
            outlined,
        )
    affine = outlined.affine.copy()
    affine[:, :, :2] /= 1 - inset
    boards = OutlinedModules(affine, outlined.step, outlined.snr)
    boards = on_found_pads(boards, outline, module_pads, found_uv, pads_show)
    places = boards.placed(module_pads)  # (B, K, 2)
    pitch = np.linalg.svd(boards.affine[:, :, :2], compute_uv=False)[:, 0]
    reach = np.repeat(ON_PLACE_PITCHES * pitch, places.shape[1])
    flat = places.reshape(-1, 2)
    if len(found_uv):
        distance, index = cKDTree(found_uv).query(flat)
        held = distance < reach
        on_place = np.zeros(len(found_uv), bool)
        on_place[index[held]] = True
    else:
        held = np.zeros(len(flat), bool)
        on_place = np.zeros(0, bool)
    corners = boards.placed(outline)
    inside = _in_triangles(found_uv, corners, 0.05)
    in_gap = ~inside & (_near_outlines(found_uv, corners, GAP_PITCHES * pitch) >= 2)
    kept = np.flatnonzero((on_place | ~inside) & ~in_gap)
    added, added_reach = flat[~held], reach[~held]
    # places of two boards within reach of each other are one pad
    keep = np.ones(len(added), bool)
    if len(added) > 1:
        tree = cKDTree(added)
        for i in range(len(added)):
            if keep[i]:
                near = np.array(tree.query_ball_point(added[i], added_reach[i]), int)
                keep[near[near > i]] = False
    return kept, on_place[kept], added[keep], boards
