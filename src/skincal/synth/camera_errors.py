"""What a real camera gets wrong, applied to a rendered capture: the frames stay what the
scene looks like, but the capture folder describes them imperfectly, as a real camera's does.

- ``depth_scale_error``: depth values ``(1 + e)`` times too long (a depth unit off);
- ``depth_shift_px``: depth misaligned against colour by ``(du, dv)`` pixels (an extrinsic
  error between the depth and colour cameras);
- ``focal_error``: ``intrinsic.json``'s focal lengths ``(1 + e)`` times the true ones;
- ``depth_warp_mm``: a smooth error field over the image (0.5-2 cycles across it), up to this
  many millimetres, added to the depth (a stereo camera's low-frequency bias);
- ``lens``: the frames as a distorting lens takes them (``brown_conrady`` coefficients), with
  the coefficients written beside them, so a reader that undistorts gets the scene back;
  ``declare_lens=False`` leaves them out, as a folder that forgot them would.

The truth is the scene's: the errors are what the calibration must withstand or detect.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from skincal.capture.types import Capture, Frame, LensDistortion
from skincal.errors import SkincalError


@dataclass(frozen=True)
class CameraErrors:
    depth_scale_error: float = 0.0
    depth_shift_px: tuple[float, float] = (0.0, 0.0)
    focal_error: float = 0.0
    lens: tuple[float, ...] | None = None  # brown_conrady k1 k2 p1 p2 k3
    declare_lens: bool = True
    depth_warp_mm: float = 0.0
    seed: int = 0  # draws the warp's field

    def __post_init__(self):
        for name, value, limit in (
            ("--depth-scale-error", self.depth_scale_error, 0.2),
            ("--focal-error", self.focal_error, 0.2),
            ("--depth-shift", max(abs(v) for v in self.depth_shift_px), 20.0),
            ("--depth-warp-mm", self.depth_warp_mm, 10.0),
        ):
            if not np.isfinite(value) or abs(value) > limit:
                raise SkincalError(f"must be within ±{limit:g}, got {value}", field=name)
        if self.lens is not None and (len(self.lens) != 5 or not np.all(np.abs(self.lens) < 1.0)):
            raise SkincalError("expected 5 coefficients k1,k2,p1,p2,k3 under 1", field="--lens")

    def to_json(self) -> dict:
        return {
            "depth_scale_error": self.depth_scale_error,
            "depth_shift_px": list(self.depth_shift_px),
            "focal_error": self.focal_error,
            "lens": None if self.lens is None else list(self.lens),
            "declare_lens": self.declare_lens,
            "depth_warp_mm": self.depth_warp_mm,
            "seed": self.seed,
        }


def parse_numbers(text: str, n: int, option: str) -> list[float]:
    """``n`` comma-separated finite numbers of a command-line option."""
    from skincal.validate import parse_number

    parts = text.split(",")
    if len(parts) != n:
        raise SkincalError(f"expected {n} comma-separated numbers, got '{text}'", field=option)
    return [parse_number(p, path=None, field=option) for p in parts]


def warp_field(intrinsics, amplitude_mm: float, rng: np.random.Generator) -> np.ndarray:
    """(H, W) float32 millimetres: four random plane waves of 0.5-2 cycles across the image,
    scaled so that the largest value is ``amplitude_mm``."""
    v, u = np.mgrid[: intrinsics.height, : intrinsics.width] / max(intrinsics.width, 1)
    field = np.zeros(u.shape)
    for _ in range(4):
        angle, cycles, phase = rng.uniform(0, np.pi), rng.uniform(0.5, 2.0), rng.uniform(0, 6.3)
        field += np.cos(2 * np.pi * cycles * (np.cos(angle) * u + np.sin(angle) * v) + phase)
    return (amplitude_mm * field / np.abs(field).max()).astype(np.float32)


def with_camera_errors(capture: Capture, errors: CameraErrors) -> Capture:
    """``capture`` (pinhole, exact) as a camera with ``errors`` would record it."""
    import cv2

    K = capture.intrinsics
    frames = []
    rng = np.random.default_rng(errors.seed)
    for frame in capture.frames:
        color, depth = frame.color, frame.depth * (1.0 + errors.depth_scale_error)
        if errors.depth_warp_mm:
            depth = np.where(depth > 0, depth + 1e-3 * warp_field(K, errors.depth_warp_mm, rng), 0)
        du, dv = errors.depth_shift_px
        if du or dv:
            shift = np.float32([[1, 0, du], [0, 1, dv]])
            depth = cv2.warpAffine(
                depth, shift, (K.width, K.height), flags=cv2.INTER_NEAREST, borderValue=0
            )
        if errors.lens is not None:
            # every raw pixel sees the scene where the lens bends its ray from
            u, v = np.meshgrid(np.arange(K.width, dtype=float), np.arange(K.height, dtype=float))
            raw = np.stack([u, v], -1).reshape(-1, 1, 2)
            seen = cv2.undistortPoints(raw, K.K, np.array(errors.lens), P=K.K)
            seen = seen.reshape(K.height, K.width, 2).astype(np.float32)
            color = cv2.remap(color, seen[..., 0], seen[..., 1], cv2.INTER_LINEAR)
            depth = cv2.remap(depth, seen[..., 0], seen[..., 1], cv2.INTER_NEAREST)
        frames.append(Frame(color, depth.astype(np.float32), frame.name, frame.T_link_cam))
    scale = 1.0 + errors.focal_error
    intrinsics = replace(K, fx=K.fx * scale, fy=K.fy * scale)
    lens = None
    if errors.lens is not None and errors.declare_lens:
        lens = LensDistortion("brown_conrady", tuple(float(c) for c in errors.lens))
    return Capture(intrinsics, frames, capture.source, lens)
