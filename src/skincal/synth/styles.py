"""Looks of a capture: lighting, background, sensor; every number drawn from a seeded range.

A style names ranges, not values, so that nothing downstream can be tuned to one look.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from skincal.errors import SkincalError


@dataclass(frozen=True)
class StyleRanges:
    """(low, high) ranges a ``Look`` is drawn from."""

    exposure: tuple[float, float] = (0.8, 1.15)
    ambient: tuple[float, float] = (0.15, 0.3)
    ring_light: tuple[float, float] = (0.7, 1.0)
    side_light: tuple[float, float] = (0.0, 0.4)
    specular: tuple[float, float] = (0.15, 0.4)  # PCB soldermask gloss
    pad_specular: tuple[float, float] = (0.3, 0.8)
    shininess: tuple[float, float] = (30.0, 90.0)
    blur_px: tuple[float, float] = (0.4, 0.9)
    read_noise: tuple[float, float] = (1.0, 3.0)  # 8-bit DN
    shot_noise: tuple[float, float] = (0.02, 0.06)
    jpeg_probability: float = 0.3
    clutter: tuple[int, int] = (3, 8)
    green_clutter_probability: float = 0.4
    background_contrast: tuple[float, float] = (0.2, 0.6)
    distance_m: tuple[float, float] = (0.3, 0.5)


STYLES: dict[str, StyleRanges] = {
    "default": StyleRanges(),
    "lab": StyleRanges(
        specular=(0.08, 0.2),
        pad_specular=(0.15, 0.35),
        side_light=(0.2, 0.5),
        clutter=(0, 3),
        green_clutter_probability=0.1,
        background_contrast=(0.05, 0.2),
        jpeg_probability=0.0,
    ),
    "clutter": StyleRanges(
        clutter=(8, 14), green_clutter_probability=0.9, background_contrast=(0.5, 0.9)
    ),
    "glare": StyleRanges(
        specular=(0.4, 0.8),
        pad_specular=(0.8, 1.6),
        shininess=(60.0, 200.0),
        ring_light=(0.9, 1.3),
        exposure=(1.0, 1.3),
    ),
    "dim": StyleRanges(
        exposure=(0.45, 0.7), read_noise=(2.5, 5.0), shot_noise=(0.05, 0.1), jpeg_probability=0.6
    ),
    # broad highlights from a strong lamp beside the camera on glossy soldermask: many pads
    # clip to white (about 18 % of the visible taxels on training parts, against 5-10 % under
    # `glare`, whose highlights are sharp and come from the ring light at a high exposure)
    "gloss": StyleRanges(
        exposure=(0.85, 1.1),
        ring_light=(0.7, 1.0),
        side_light=(0.5, 0.9),
        specular=(0.25, 0.5),
        pad_specular=(0.9, 1.5),
        shininess=(15.0, 55.0),
    ),
    "mixed": StyleRanges(
        exposure=(0.7, 1.2),
        specular=(0.2, 0.5),
        pad_specular=(0.4, 1.0),
        shininess=(40.0, 120.0),
        side_light=(0.2, 0.6),
        blur_px=(0.6, 1.1),
        clutter=(4, 10),
        green_clutter_probability=0.6,
        jpeg_probability=0.5,
    ),
}
# the detector's training looks; `glare` and `mixed` are kept out, so that its benchmark
# measures on looks it never saw
TRAINING_STYLES = ("default", "lab", "clutter", "dim", "gloss")


@dataclass(frozen=True)
class Look:
    """One draw from a style: the values a capture is rendered with."""

    style: str
    exposure: float
    ambient: float
    ring_light: float
    side_light: float
    specular: float
    pad_specular: float
    shininess: float
    blur_px: float
    read_noise: float
    shot_noise: float
    jpeg_quality: int | None
    clutter: int
    green_clutter: bool
    background_contrast: float


def draw_look(style: str, rng: np.random.Generator) -> Look:
    if style not in STYLES:
        raise SkincalError(f"unknown style '{style}'; styles: {', '.join(STYLES)}", field="--style")
    ranges = STYLES[style]
    values = {}
    for f in fields(StyleRanges):
        value = getattr(ranges, f.name)
        if isinstance(value, tuple) and isinstance(value[0], int):
            values[f.name] = int(rng.integers(value[0], value[1] + 1))
        elif isinstance(value, tuple):
            values[f.name] = float(rng.uniform(*value))
    jpeg = int(rng.integers(80, 96)) if rng.random() < ranges.jpeg_probability else None
    green = bool(rng.random() < ranges.green_clutter_probability)
    values.pop("distance_m")
    return Look(style=style, jpeg_quality=jpeg, green_clutter=green, **values)


NOMINAL_IRRADIANCE = 0.9  # ambient + ring light at 0.4 m, facing the camera


def linear_albedo(rgb8: np.ndarray) -> np.ndarray:
    """Linear reflectance that renders as ``rgb8`` (8-bit) under nominal light (the inverse
    of the colour sensor's response curve)."""
    return (np.asarray(rgb8, dtype=float) / 255.0) ** 2 / NOMINAL_IRRADIANCE


def skin_green_rgb8(rng: np.random.Generator) -> np.ndarray:
    """An 8-bit PCB green as the camera sees it, inside the range measured on the iCub skin
    (R 0-80, G 52-180, B 14-130)."""
    g = rng.uniform(70, 160)
    return np.array([rng.uniform(0.05, 0.45) * g, g, rng.uniform(0.25, 0.7) * g])


def skin_green(rng: np.random.Generator) -> np.ndarray:
    """Linear reflectance of a PCB green (see ``skin_green_rgb8``)."""
    return linear_albedo(skin_green_rgb8(rng))
