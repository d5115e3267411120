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

``wide=True`` draws a look far more widely, for training on it: the same kind of pad
(lighter, darker, outlined, solid), but any board and pad hue, pads 25 % smaller or larger,
rims and traces or none, stains on the board, and the camera's white balance, defocus, motion
blur and JPEG. The test looks are drawn narrow, as real skin of that kind looks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
    # wide draws only (``wide=True``); the narrow looks leave them at no effect
    ring_gain: float = 0.35  # an outlined pad's ring albedo over the board's
    stain_cover: float = 0.0  # the share of the board under stains
    stain_rgb8: np.ndarray = field(default_factory=lambda: np.zeros(3))
    white_balance: np.ndarray = field(default_factory=lambda: np.ones(3))  # gains on radiance
    defocus_px: float = 0.0  # Gaussian sigma, on top of the style's blur
    motion_px: float = 0.0  # length of a straight motion streak
    motion_deg: float = 0.0
    jpeg_quality: int | None = None  # overrides the style's when set

    def board_albedo(self, rng: np.random.Generator) -> np.ndarray:
        """A module's board albedo (linear): the look's colour, a few per cent apart per
        module (boards of one part come from different batches)."""
        return linear_albedo(np.clip(self.board_rgb8 * rng.uniform(0.93, 1.07, 3), 0, 255))


def look_rng(seed: int) -> np.random.Generator:
    """The random stream of a capture's skin look, apart from the capture's own."""
    return np.random.default_rng([int(seed), 0x5C1])


def draw_skin_look(name: str, rng: np.random.Generator, wide: bool = False) -> SkinLook | None:
    """A draw of look ``name``; ``None`` for ``twin`` (the renderer's own look). ``wide``:
    drawn far more widely, for training (module docstring)."""
    if name not in SKIN_LOOKS:
        raise SkincalError(
            f"unknown skin look '{name}'; looks: {', '.join(SKIN_LOOKS)}", field="--skin-look"
        )
    if name == "twin":
        return None
    if wide:
        return _wide(_narrow(name, rng), rng)
    return _narrow(name, rng)


def _any_hue(rng: np.random.Generator, low: float = 25.0, high: float = 235.0) -> np.ndarray:
    """(3,) an 8-bit colour of any hue and saturation, from dark to light."""
    return rng.uniform(low, high, 3)


def _wide(look: SkinLook, rng: np.random.Generator) -> SkinLook:
    """``look`` with everything but its kind of pad drawn widely."""
    from dataclasses import replace

    board = _any_hue(rng)
    pad_rgb8 = look.pad_rgb8
    if look.pads == "solid":
        # any colour, but away from the board's: a solid pad is seen by its contrast
        pad_rgb8 = _any_hue(rng)
        while np.abs(pad_rgb8 - board).max() < 50:
            pad_rgb8 = _any_hue(rng)
    gain = look.pad_gain
    if look.pads == "lighter":
        gain = rng.uniform(1.2, 2.0) * rng.uniform(0.8, 1.2, 3)
    elif look.pads == "darker":
        gain = rng.uniform(0.3, 0.75) * rng.uniform(0.85, 1.15, 3)
    return replace(
        look,
        board_rgb8=board,
        pad_gain=gain,
        pad_rgb8=pad_rgb8,
        rim=bool(rng.random() < 0.4),
        traces=bool(rng.random() < 0.5),
        ring_m=rng.uniform(0.12e-3, 0.5e-3) if look.pads == "outlined" else 0.0,
        ring_gain=rng.uniform(0.15, 0.6),
        radius_scale=rng.uniform(0.75, 1.25),
        stain_cover=rng.uniform(0.0, 0.15) if rng.random() < 0.5 else 0.0,
        stain_rgb8=_any_hue(rng, 40, 200),
        white_balance=rng.uniform(0.8, 1.2, 3),
        defocus_px=rng.uniform(0.0, 1.5) if rng.random() < 0.4 else 0.0,
        motion_px=rng.uniform(1.0, 4.0) if rng.random() < 0.3 else 0.0,
        motion_deg=rng.uniform(0, 180),
        jpeg_quality=int(rng.integers(35, 90)) if rng.random() < 0.5 else None,
    )


def _narrow(name: str, rng: np.random.Generator) -> SkinLook:
    """A draw of the look ``name`` (not ``twin``) as real skin of that kind looks."""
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
