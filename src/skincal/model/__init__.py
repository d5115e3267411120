"""Skin models from the robot's own files: layouts, positions files, URDF frames; the linter.

Heavy libraries (yourdfpy, trimesh) load only when a URDF or mesh is used.
"""

from skincal.model.builders import (
    flat_model_from_layout,
    model_from_module_frames,
    model_from_positions,
    model_from_urdf,
)
from skincal.model.layout import LayoutSensor, SkinLayout, read_layout
from skincal.model.positions import PositionsFile, read_positions, write_positions
from skincal.model.skin_model import ModulePlacement, SkinModel

__all__ = [
    "LayoutSensor",
    "ModulePlacement",
    "PositionsFile",
    "SkinLayout",
    "SkinModel",
    "flat_model_from_layout",
    "model_from_module_frames",
    "model_from_positions",
    "model_from_urdf",
    "read_layout",
    "read_positions",
    "write_positions",
]
