"""What the skin itself looks like in a twin capture: the board, the pads, rims and traces.

``twin`` is the twin's own look (the one the shipped detector was trained on): green PCB,
lighter yellower pads with a dark rim, traces. The others are looks of real skin and of other
renderers, drawn from seeded ranges, that the detector never saw in training:

- ``plain``: green PCB, plain lighter pads, no rims, no traces (an independent renderer's
  look);
- ``gold``: the flexible gold triangles of the arms: the whole board copper-gold, each pad a
  circle outlined by a thin dark ring on the same gold;
- ``copper``: solid copper discs on green soldermask (the palm and fingertip boards);
- ``dark``: pads darker than a board of any hue (a dielectric layer over the pads).

A non-``twin`` look draws from its own random stream (``look_rng``), so the twin's captures
of a seed are the same with or without this module.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.errors import SkincalError
from skincal.synth.styles import linear_albedo, skin_green_rgb8

# the shipped detector was trained on the first only; the others are looks it never saw
SKIN_LOOKS = ("twin", "plain", "gold", "copper", "dark")


@dataclass(frozen=True)
class SkinLook:
    """One draw of a look. ``pads``: ``lighter``, ``darker``, ``outlined`` or ``solid``
    (``pad_rgb8``); ``pad_gain`` (3,) the pads' albedo over the board's (lighter, darker);
    ``ring_m`` an outlined pad's ring width (metres); ``radius_scale`` the pads' radius over
    the layout's; ``board_rgb8`` (3,) the board as the camera sees it under nominal light."""

    name: str
    board_rgb8: np.ndarray
    pads: str
    pad_gain: np.ndarray
    pad_rgb8: np.ndarray
    rim: bool
    traces: bool
    ring_m: float
    radius_scale: float

    def board_albedo(self, rng: np.random.Generator) -> np.ndarray:
        """A module's board albedo (linear): the look's colour, a few per cent apart per
        module (boards of one part come from different batches)."""
        return linear_albedo(np.clip(self.board_rgb8 * rng.uniform(0.93, 1.07, 3), 0, 255))


def look_rng(seed: int) -> np.random.Generator:
    """The random stream of a capture's skin look, apart from the capture's own."""
    return np.random.default_rng([int(seed), 0x5C1])


def draw_skin_look(name: str, rng: np.random.Generator) -> SkinLook | None:
    """A draw of look ``name``; ``None`` for ``twin`` (the renderer's own look)."""
    if name not in SKIN_LOOKS:
        raise SkincalError(
            f"unknown skin look '{name}'; looks: {', '.join(SKIN_LOOKS)}", field="--skin-look"
        )
    if name == "twin":
        return None
    none = np.zeros(3)
    if name == "plain":
        return SkinLook(
            name,
            skin_green_rgb8(rng),
            "lighter",
            rng.uniform(1.25, 1.7) * np.array([1.0, 1.0, 1.0]) * rng.uniform(0.9, 1.1, 3),
            none,
            False,
            False,
            0.0,
            rng.uniform(0.8, 1.2),
        )
    if name == "gold":
        gold = np.array([rng.uniform(170, 225), rng.uniform(125, 170), rng.uniform(50, 100)])
        return SkinLook(
            name, gold, "outlined", none, none, False, False, rng.uniform(0.15e-3, 0.3e-3), 1.0
        )
    if name == "copper":
        mask = np.array([rng.uniform(10, 50), rng.uniform(70, 130), rng.uniform(25, 70)])
        copper = np.array([rng.uniform(190, 240), rng.uniform(100, 150), rng.uniform(60, 100)])
        return SkinLook(
            name, mask, "solid", none, copper, False, False, 0.0, rng.uniform(1.0, 1.25)
        )
    board = rng.uniform(90, 220, 3)
    return SkinLook(
        name,
        board,
        "darker",
        rng.uniform(0.45, 0.7) * rng.uniform(0.9, 1.1, 3),
        none,
        bool(rng.random() < 0.5),
        bool(rng.random() < 0.5),
        0.0,
        rng.uniform(0.8, 1.2),
    )
