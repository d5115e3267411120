"""Rigid transforms, rigid fits and plane fits on plain numpy arrays (metres, radians)."""

from skincal.geometry.fit import RigidFit, fit_plane, fit_rigid, fit_rigid_2d
from skincal.geometry.transforms import (
    apply_transform,
    invert_transform,
    make_transform,
    rotation_about_z,
)

__all__ = [
    "RigidFit",
    "apply_transform",
    "fit_plane",
    "fit_rigid",
    "fit_rigid_2d",
    "invert_transform",
    "make_transform",
    "rotation_about_z",
]
