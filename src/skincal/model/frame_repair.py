"""Module frames that disagree with the layout by a swap or a longer cycle of modules, told
apart and exchanged back (``skincal model export --repair``).

lint's layout check (``lint._layout_vs_3d``) finds modules whose 3D centres break the layout's
distances to their neighbours and whose exchange mends them: module ``b`` sits in module
``a``'s frame. The builder must not carry such a cycle into a new file (the left lower leg
mirrored from the URDF's right frames puts modules 38 and 41 about 17 mm off: the URDF's 43/46
swap, mirrored). With ``repair`` the frames are exchanged so that each module sits where the
layout puts it; the layout is taken as right, because it is what the robot's software reads
ids from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.errors import ModelError
from skincal.model.layout import SkinLayout


@dataclass(frozen=True)
class FrameCycle:
    """Modules whose frames are exchanged: module ``modules[i + 1]`` sits in the frame that
    names ``modules[i]`` (and the first in the last's). ``kind``: swap (two) or
    permutation."""

    kind: str
    modules: tuple[int, ...]

    def describe(self) -> str:
        return f"{self.kind} of modules {list(self.modules)}"


def layout_cycles(layout: SkinLayout, frames: dict[int, np.ndarray], name: str) -> list[FrameCycle]:
    """The swaps and permutations of ``frames`` (module id -> (4, 4) ``T_link_module``)
    against ``layout``, as lint's layout check reports them for source ``name``."""
    from skincal.model.lint import LintReport, _layout_vs_3d

    report = LintReport()
    _layout_vs_3d(layout, {m: T[:3, 3] for m, T in frames.items()}, name, report)
    return [
        FrameCycle(f.check.split("-", 1)[1], tuple(int(m) for m in f.triangles))
        for f in report.findings
        if f.check in ("layout-swap", "layout-permutation")
    ]


def exchanged_frames(
    frames: dict[int, np.ndarray], cycles: list[FrameCycle]
) -> dict[int, np.ndarray]:
    """``frames`` with every cycle undone: module ``b`` given the frame of ``a`` where ``b``
    sits there (``FrameCycle``)."""
    out = dict(frames)
    for cycle in cycles:
        ring = cycle.modules
        for a, b in zip(ring, ring[1:] + ring[:1], strict=True):
            out[b] = frames[a]
    return out


def checked_frames(
    layout: SkinLayout, frames: dict[int, np.ndarray], name: str, repair: bool
) -> tuple[dict[int, np.ndarray], list[FrameCycle]]:
    """``frames`` with its cycles against ``layout`` exchanged back when ``repair``; without
    it a ``ModelError`` that names them. Returns the frames and the cycles undone."""
    cycles = layout_cycles(layout, frames, name)
    if cycles and not repair:
        found = "; ".join(c.describe() for c in cycles)
        raise ModelError(
            f"{name} disagree with the layout by a {found} (each sits "
            "where the layout puts the next): give --repair to exchange their frames as the "
            "layout places them, or correct the frames or the layout",
            field="--repair",
        )
    return (exchanged_frames(frames, cycles) if cycles else frames), cycles
