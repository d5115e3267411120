"""The cascade's cheap gates: depth (drop what is not the skin's surface) and colour (keep
skin-green pixels). They confine the dense pass to the skin's region."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.errors import SkincalError


@dataclass(frozen=True)
class ColorGate:
    """Per-channel boxes in RGB (the thesis: R 0-80, G 52-180, B 14-130) or HSV (OpenCV
    ranges: H 0-179, S and V 0-255)."""

    space: str = "rgb"
    low: tuple[int, int, int] = (0, 52, 14)
    high: tuple[int, int, int] = (80, 180, 130)

    def mask(self, color: np.ndarray) -> np.ndarray:
        """(H, W) bool of pixels inside the box."""
        import cv2

        image = np.ascontiguousarray(color)
        if self.space == "hsv":
            image = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
        elif self.space != "rgb":
            raise SkincalError(f"unknown colour space '{self.space}' (rgb or hsv)", field="space")
        # cv2.inRange is the same inclusive box test as numpy's, ~10x faster on a frame
        return cv2.inRange(image, self.low, self.high) > 0

    @classmethod
    def learn(
        cls, positives: np.ndarray, space: str = "rgb", coverage: float = 0.995, margin: int = 4
    ) -> ColorGate:
        """The box holding ``coverage`` of the pixels of positive cutouts (N, h, w, 3)
        around their centres, widened by ``margin``."""
        import cv2

        if len(positives) == 0:
            raise SkincalError("no positive cutouts to learn the colour gate from")
        h, w = positives.shape[1:3]
        centre = positives[:, h // 2 - 2 : h // 2 + 2, w // 2 - 2 : w // 2 + 2].reshape(-1, 3)
        if space == "hsv":
            centre = cv2.cvtColor(centre[None].astype(np.uint8), cv2.COLOR_RGB2HSV)[0]
        tail = (1 - coverage) / 2 * 100
        low = np.clip(np.percentile(centre, tail, axis=0) - margin, 0, 255).astype(int)
        high = np.clip(np.percentile(centre, 100 - tail, axis=0) + margin, 0, 255).astype(int)
        return cls(space, tuple(int(v) for v in low), tuple(int(v) for v in high))


RGB_THESIS = ColorGate()
# The HSV variant: green hue, any brightness above the sensor floor. The thesis's box loses dim
# skin (G < 52) and pads' surroundings washed out by highlights; this keeps 96-100 % of visible
# taxels inside the gate on training-part frames of every training style, for ~20 % more area.
HSV_GREEN = ColorGate("hsv", (30, 40, 15), (100, 255, 255))
# no colour assumed: only the depth gate confines the dense pass (skin of any look)
ANY_COLOUR = ColorGate("rgb", (0, 0, 0), (255, 255, 255))
GATES = {"thesis": RGB_THESIS, "hsv": HSV_GREEN, "any": ANY_COLOUR}


def depth_range_auto(
    depth: np.ndarray, min_m: float = 0.15, max_m: float = 1.2, margin_m: float = 0.08
) -> tuple[float, float]:
    """The nearest strong mode of the depth histogram, +- ``margin_m``, from where it first
    stands out at the latest: the skin is the surface the camera was pointed at, nearer than
    the room behind it (and a large surface sloping away beside it, whose mode lies further
    than the margin from its near end, must not cut the skin off)."""
    valid = depth[(depth > min_m) & (depth < max_m)]
    if valid.size < 100:
        return (min_m, max_m)
    hist, edges = np.histogram(valid, bins=np.arange(min_m, max_m + 0.01, 0.01))
    smooth = np.convolve(hist, np.ones(5) / 5, mode="same")
    strong = np.flatnonzero(smooth >= 0.2 * smooth.max())
    peak = strong[0]
    while peak + 1 < len(smooth) and smooth[peak + 1] >= smooth[peak]:
        peak += 1
    centre = (edges[peak] + edges[peak + 1]) / 2
    return (max(min_m, min(centre - margin_m, edges[strong[0]])), centre + margin_m + 0.05)


def depth_ranges(
    depth: np.ndarray, count: int, min_m: float = 0.15, max_m: float = 1.2
) -> list[tuple[float, float]]:
    """Up to ``count`` depth ranges (metres), nearest first: ``depth_range_auto``'s, then
    that of the depths beyond it, and so on (a box in front of the skin takes the first;
    the skin is then the next). Fewer where the depths beyond hold too few pixels."""
    ranges: list[tuple[float, float]] = []
    low = min_m
    while len(ranges) < count and low < max_m:
        if np.count_nonzero((depth > low) & (depth < max_m)) < 100:
            break
        ranges.append(depth_range_auto(depth, low, max_m))
        low = ranges[-1][1]
    return ranges


def depth_gate(depth: np.ndarray, depth_range: tuple[float, float] | None = None) -> np.ndarray:
    """(H, W) bool of pixels inside ``depth_range`` (metres; automatic when None)."""
    low, high = depth_range or depth_range_auto(depth)
    return (depth >= low) & (depth <= high)


def skin_holes_filled(
    depth: np.ndarray, skin: np.ndarray, span_px: float
) -> tuple[np.ndarray, np.ndarray]:
    """``skin`` (H, W) bool and ``depth`` (H, W) metres with the skin's holes filled: pixels
    without depth (0) that a closing of ``skin`` by a disc of ``span_px`` pixels (about a
    module's side) takes in become skin, their depth the skin's nearest them (from the
    hole's rim inwards, each ring the mean of the skin within a few pixels, the reach
    doubled until the hole is full: a mean over the whole span would take in skin a curved
    part holds centimetres further). A shiny board saturates the depth camera and leaves a
    hole of its own shape, where the boards are to be looked for; pixels with another
    surface's depth stay out. Returns (skin, depth)."""
    import cv2

    holes = depth <= 0
    if not skin.any() or not holes.any():
        return skin, depth
    radius = max(1, int(round(span_px / 2)))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    closed = cv2.morphologyEx(skin.astype(np.uint8), cv2.MORPH_CLOSE, disc).astype(bool)
    filled = closed & holes
    if not filled.any():
        return skin, depth
    out = np.where(skin, depth, 0).astype(np.float32)
    known = skin.copy()
    sigma = 1.0
    while True:
        weight = cv2.GaussianBlur(known.astype(np.float32), (0, 0), sigma)
        total = cv2.GaussianBlur(np.where(known, out, 0).astype(np.float32), (0, 0), sigma)
        # a pixel is filled once a tenth of its neighbourhood is known skin
        missing = filled & ~known
        new = missing & (weight > 0.1)
        out[new] = total[new] / weight[new]
        known |= new
        if not (missing & ~new).any() or sigma > span_px:
            break
        sigma *= 2
    filled &= known
    result = depth.astype(np.float32, copy=True)
    result[filled] = out[filled]
    return skin | filled, result


# Neighbouring pixels of one surface differ by less than this in depth: at 0.3-0.6 m a
# pixel spans about 0.5 mm, so a surface seen at 80 degrees steps 3 mm a pixel, its noise
# and the 1 mm quantisation less; another object stands centimetres apart
SURFACE_JUMP_M = 0.01


def skin_surfaces(depth: np.ndarray, skin: np.ndarray, neck_px: float = 0.0) -> np.ndarray:
    """(H, W) int32: the connected surfaces of ``skin`` (H, W) bool, labelled 1, 2, ...
    (0 off them): pixels joined where neighbouring depths (``depth`` (H, W) metres) differ
    by less than ``SURFACE_JUMP_M``. The pixels beside a jump are left out, so that a line
    of flying pixels (depths between the two surfaces) joins nothing. A ball or a box at
    the skin's depth is a surface of its own. With ``neck_px`` > 0 (pixels), surfaces joined
    only through a neck narrower than that are told apart (a box touching the skin at a
    corner, where the jump between them stops short): the surfaces are opened by a disc of
    that diameter, and the pixels the opening took off go to the nearest surface left."""
    import cv2

    depth = np.asarray(depth, np.float32)
    valid = depth > 0
    # a hole (no depth) is no jump: it is left out of the skin by the gate, or filled
    jump_x = (np.abs(np.diff(depth, axis=1)) > SURFACE_JUMP_M) & valid[:, 1:] & valid[:, :-1]
    jump_y = (np.abs(np.diff(depth, axis=0)) > SURFACE_JUMP_M) & valid[1:] & valid[:-1]
    jump = np.zeros(depth.shape, bool)
    jump[:, 1:] |= jump_x
    jump[:, :-1] |= jump_x
    jump[1:] |= jump_y
    jump[:-1] |= jump_y
    beside = cv2.dilate(jump.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    joined = (skin & ~beside).astype(np.uint8)
    _, whole = cv2.connectedComponents(joined, connectivity=4)
    diameter = int(round(neck_px))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (max(diameter, 1),) * 2)
    opened = cv2.morphologyEx(joined, cv2.MORPH_OPEN, disc)
    if diameter < 3 or not opened.any():
        return whole.astype(np.int32)
    from scipy import ndimage

    count, labels = cv2.connectedComponents(opened, connectivity=4)
    _, (rows, cols) = ndimage.distance_transform_edt(opened == 0, return_indices=True)
    nearest = labels[rows, cols]
    # a part too thin for the disc and apart from every surface left stays on its own
    apart = whole != whole[rows, cols]
    nearest[apart] = count + whole[apart]
    return np.where(joined > 0, nearest, 0).astype(np.int32)


def surface_at(labels: np.ndarray, uv: np.ndarray, reach_px: float) -> np.ndarray:
    """(N,) int32: the surface (``skin_surfaces``' label) most of the labelled pixels within
    ``reach_px`` of each of ``uv`` (N, 2) pixels lie on; 0 where none is labelled (a pad
    in a hole of the depth, or beside a jump)."""
    uv = np.asarray(uv, float).reshape(-1, 2)
    h, w = labels.shape
    r = max(1, int(round(reach_px)))
    offsets = np.arange(-r, r + 1)
    du, dv = np.meshgrid(offsets, offsets)
    u = np.clip(np.round(uv[:, 0]).astype(int)[:, None] + du.ravel(), 0, w - 1)
    v = np.clip(np.round(uv[:, 1]).astype(int)[:, None] + dv.ravel(), 0, h - 1)
    window = labels[v, u]  # (N, (2r + 1)^2)
    out = np.zeros(len(uv), np.int32)
    for i, values in enumerate(window):
        values = values[values > 0]
        if len(values):
            out[i] = np.bincount(values).argmax()
    return out


def candidate_mask(
    color: np.ndarray,
    depth: np.ndarray | None,
    gate: ColorGate = RGB_THESIS,
    depth_range: tuple[float, float] | None = None,
    grow_px: int = 10,
) -> np.ndarray:
    """Pixels the dense pass must cover: colour gate AND depth gate (holes allowed), grown
    by ``grow_px`` so windows around pads whose centre fails the gate are still evaluated."""
    import cv2

    mask = gate.mask(color)
    if depth is not None:
        near = depth_gate(depth, depth_range) | (depth == 0)
        mask &= near
    mask = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    return cv2.dilate(mask, np.ones((2 * grow_px + 1,) * 2, np.uint8)).astype(bool)
