"""The project's own demo part: a 12-module layout wrapped on a cylinder shell.

Needs nothing outside the package. The shell is a cylinder of radius ``DEMO_RADIUS_M`` about the
frame's y axis; the layout's x runs around it, its y along it, and each module sits tangent to
the shell at its reference point. Its exact module frames make a construction with a known
answer: a model built from them must put every pad where the frames say.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from skincal.model.layout import SkinLayout, read_layout
from skincal.model.module_geometry import GUI_UNIT_M

DEMO_FRAME = "demo_link"
DEMO_RADIUS_M = 0.045


def demo_layout_path() -> Path:
    return Path(str(resources.files("skincal.data") / "demo_part.ini"))


def demo_layout() -> SkinLayout:
    return read_layout(demo_layout_path())


def wrap_on_cylinder(points_gui: np.ndarray, radius_m: float = DEMO_RADIUS_M) -> np.ndarray:
    """Layout points (N, 2) GUI units -> (N, 3) metres on the cylinder (arc length preserved)."""
    xy = np.asarray(points_gui, dtype=float) * GUI_UNIT_M
    theta = xy[:, 0] / radius_m
    return np.c_[radius_m * np.sin(theta), xy[:, 1], radius_m * np.cos(theta)]


def demo_module_frames(
    layout: SkinLayout | None = None,
    radius_m: float = DEMO_RADIUS_M,
    x_axis_offsets_rad: dict[int, float] | None = None,
) -> dict[int, np.ndarray]:
    """Module id -> ``T_demo_module`` (4, 4): origin on the shell at the module's reference
    point, z outward (radial), x along the layout's x (around the shell), rotated about z by
    ``x_axis_offsets_rad[id]`` when given (to test that the x axis is not trusted)."""
    layout = layout or demo_layout()
    frames = {}
    for sensor in layout.modules:
        origin = wrap_on_cylinder(sensor.xy[None], radius_m)[0]
        theta = sensor.x * GUI_UNIT_M / radius_m
        z = np.array([np.sin(theta), 0.0, np.cos(theta)])
        x = np.array([np.cos(theta), 0.0, -np.sin(theta)])
        offset = (x_axis_offsets_rad or {}).get(sensor.module_id, 0.0)
        y = np.cross(z, x)
        x, y = np.cos(offset) * x + np.sin(offset) * y, -np.sin(offset) * x + np.cos(offset) * y
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, origin
        frames[sensor.module_id] = T
    return frames
