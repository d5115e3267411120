"""How far the depth image sits from the colour image: a depth camera whose extrinsics to the
colour camera are a little off writes "aligned" depth a pixel or two beside the colour.

Where the depth jumps (the limb's silhouette against the room, an occluding edge), the colour
has an edge too. The offset ``(du, dv)`` at which the colour's gradient is strongest under
the depth's jumps is the depth's misalignment: depth pixel ``(x, y)`` shows what colour pixel
``(x - du, y - dv)`` shows. Found to the sub-pixel by a parabola through the best shift's
neighbours, per frame; a capture's is the median of its frames (the cameras are rigid).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_OFFSET_PX = 4  # shifts searched each way
DEPTH_JUMP = 0.02  # neighbours this share of their depth apart: an edge in the depth
MIN_EDGE_PIXELS = 500  # fewer depth edges than this in a frame: no estimate from it
# an axis is moved (by its offset rounded) only past this: aligned captures have read up to
# 0.57 px (the demo part under the lab style's lights, 848x480), and moving such a depth by a
# pixel put a module of it under wrong ids
REALIGN_PX = 0.75


@dataclass(frozen=True)
class DepthOffset:
    """``du``, ``dv`` (pixels): depth is this far right and down of the colour; ``frames``
    the frames it was measured in; ``spread_px`` the largest distance of one frame's offset
    from it."""

    du: float
    dv: float
    frames: int
    spread_px: float

    @property
    def realigns(self) -> bool:
        """Whether the depth is moved (``shift_px`` not (0, 0))."""
        return self.shift_px != (0, 0)

    @property
    def shift_px(self) -> tuple[int, int]:
        """The whole pixels the depth is moved back by: each axis's offset rounded, where it
        is past ``REALIGN_PX``, else 0."""
        return tuple(int(round(v)) if abs(v) > REALIGN_PX else 0 for v in (self.du, self.dv))

    def to_json(self) -> dict:
        return {"du": self.du, "dv": self.dv, "frames": self.frames, "realigned": self.realigns}

    def describe(self) -> str:
        return (
            f"depth {self.du:+.1f}, {self.dv:+.1f} px off the colour "
            f"({self.frames} frames, within {self.spread_px:.1f} px)"
        )


def _depth_jumps(depth: np.ndarray) -> np.ndarray:
    """(H, W) bool: both pixels of every horizontal or vertical pair of valid depths more than
    ``DEPTH_JUMP`` of the nearer apart (both, so the edge sits between them, unbiased)."""
    d = np.asarray(depth, dtype=np.float32)
    jumps = np.zeros(d.shape, bool)
    for dy, dx in ((0, 1), (1, 0)):
        a, b = d[: d.shape[0] - dy, : d.shape[1] - dx], d[dy:, dx:]
        jump = (a > 0) & (b > 0) & (np.abs(a - b) > DEPTH_JUMP * np.minimum(a, b))
        jumps[: d.shape[0] - dy, : d.shape[1] - dx] |= jump
        jumps[dy:, dx:] |= jump
    return jumps


def _vertex(values: np.ndarray, k: int) -> float:
    """Sub-pixel position of the peak at ``k`` of ``values`` (a parabola through three)."""
    if 0 < k < len(values) - 1:
        curvature = values[k - 1] - 2 * values[k] + values[k + 1]
        if curvature < 0:
            return k + 0.5 * (values[k - 1] - values[k + 1]) / curvature
    return float(k)


def frame_depth_offset(color: np.ndarray, depth: np.ndarray) -> tuple[float, float] | None:
    """``(du, dv)`` pixels of one frame (``color`` (H, W, 3) uint8 RGB, ``depth`` (H, W)
    metres, 0: none); None with fewer than ``MIN_EDGE_PIXELS`` depth edges."""
    import cv2

    gray = cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2GRAY).astype(np.float32)
    gradient = np.hypot(
        cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    )
    ys, xs = np.nonzero(_depth_jumps(depth))
    if len(xs) < MIN_EDGE_PIXELS:
        return None
    height, width = gradient.shape
    shifts = np.arange(-MAX_OFFSET_PX, MAX_OFFSET_PX + 1)
    score = np.zeros((len(shifts), len(shifts)))
    for i, dv in enumerate(shifts):
        for j, du in enumerate(shifts):
            x, y = xs - du, ys - dv
            inside = (x >= 0) & (x < width) & (y >= 0) & (y < height)
            score[i, j] = gradient[y[inside], x[inside]].mean()
    i, j = np.unravel_index(np.argmax(score), score.shape)
    return _vertex(score[i, :], j) - MAX_OFFSET_PX, _vertex(score[:, j], i) - MAX_OFFSET_PX


def depth_offset(frames) -> DepthOffset | None:
    """The capture's ``DepthOffset`` over ``frames`` (``capture.types.Frame``); None when no
    frame shows enough depth edges."""
    found = [frame_depth_offset(f.color, f.depth) for f in frames]
    found = np.array([f for f in found if f is not None]).reshape(-1, 2)
    if not len(found):
        return None
    du, dv = np.median(found, axis=0)
    spread = float(np.max(np.linalg.norm(found - (du, dv), axis=1)))
    return DepthOffset(float(du), float(dv), len(found), spread)


def realigned_depth(depth: np.ndarray, offset: DepthOffset) -> np.ndarray:
    """``depth`` (H, W) moved back by ``offset.shift_px`` (whole pixels: depth is not
    interpolated across its edges), 0 where it leaves the image."""
    du, dv = offset.shift_px
    height, width = depth.shape
    moved = np.zeros_like(depth)
    ys, xs = slice(max(dv, 0), height + min(dv, 0)), slice(max(du, 0), width + min(du, 0))
    yt, xt = slice(max(-dv, 0), height + min(-dv, 0)), slice(max(-du, 0), width + min(-du, 0))
    moved[yt, xt] = depth[ys, xs]
    return moved
