"""Capture types. Colour ``(H, W, 3) uint8`` RGB; depth ``(H, W) float32`` metres (0 = no data);
poses ``T_link_cam`` (4, 4) when known. Camera frame: OpenCV (x right, y down, z forward)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics; ``depth_scale`` = depth units per metre in the 16-bit files."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale: float = 1000.0

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre, horizontal field of view."""
        fx = (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
        return cls(width, height, fx, fx, (width - 1) / 2.0, (height - 1) / 2.0)

    def to_json(self) -> dict:
        """Open3D ``PinholeCameraIntrinsic`` layout (column-major matrix) plus depth_scale."""
        return {
            "width": self.width,
            "height": self.height,
            "intrinsic_matrix": [self.fx, 0.0, 0.0, 0.0, self.fy, 0.0, self.cx, self.cy, 1.0],
            "depth_scale": self.depth_scale,
        }

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """(N, 3) camera-frame points -> (N, 2) pixels (u, v); points must have z > 0."""
        p = np.asarray(points_cam, dtype=float)
        return np.c_[self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy]

    def pixel_rays(self) -> np.ndarray:
        """(H, W, 3) unit ray directions in the camera frame through every pixel centre."""
        u, v = np.meshgrid(np.arange(self.width), np.arange(self.height))
        d = np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones(u.shape)], -1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)


N_COEFFS = {"none": 5, "brown_conrady": 5, "inverse_brown_conrady": 5, "kannala_brandt4": 4}
# RealSense writes 5 coefficients for every model; kannala_brandt4 uses the first 4
MAX_COEFF = 10.0  # lenses of RGB-D cameras have |k| < 1; larger is a wrong file


@dataclass(frozen=True)
class LensDistortion:
    """A lens distortion model (``N_COEFFS``) and its coefficients."""

    model: str
    coeffs: tuple[float, ...]

    @property
    def is_identity(self) -> bool:
        return self.model == "none" or not any(self.coeffs)

    def to_json(self) -> dict:
        return {"model": self.model, "coeffs": list(self.coeffs)}


@dataclass
class Frame:
    color: np.ndarray
    depth: np.ndarray
    name: str = ""
    T_link_cam: np.ndarray | None = None


@dataclass
class Capture:
    """Frames of one camera. ``distortion``: the frames are the camera's raw images, with this
    lens distortion (``capture.distortion.undistorted`` makes them pinhole); None: pinhole."""

    intrinsics: CameraIntrinsics
    frames: list[Frame] = field(default_factory=list)
    source: str = ""
    distortion: LensDistortion | None = None
