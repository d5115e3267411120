"""Geometry of the skin modules: pad offsets, pad kinds and radii.

Numbers are those of iCubSkinGui's ``Triangle_10pad.h`` and ``Triangle.h`` (GUI units of about
1 mm). On the robot the pad pitch is 1.016 times the GUI pitch (6.533 mm between neighbouring
pads), so ``pad_offsets_m`` applies that scale. Ids: ``taxel_id = module_id * 12 + pad``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

PADS_PER_MODULE = 12
GUI_UNIT_M = 1.016e-3  # metres per GUI unit on the robot (CAD pitch / GUI pitch)


class PadKind(StrEnum):
    TAXEL = "taxel"
    THERMAL = "thermal"


@dataclass(frozen=True)
class ModuleGeometry:
    """One kind of skin module.

    ``offsets_gui`` (12, 2) float64 pad centres in GUI units, before the module's rotation and
    mirror; ``kinds`` (12,) pad kinds; ``radii_gui`` (12,) pad radii in GUI units;
    ``outline_gui`` (K, 2) outline vertices; ``centre_pad`` the pad whose id names the module
    in ``taxel2Repr``. Offsets are from the module's reference point: the ``.ini`` X, Y.
    """

    name: str
    offsets_gui: np.ndarray
    kinds: tuple[PadKind, ...]
    radii_gui: np.ndarray
    outline_gui: np.ndarray
    centre_pad: int
    gui_unit_m: float = GUI_UNIT_M

    @property
    def n_pads(self) -> int:
        return len(self.kinds)

    @property
    def taxel_pads(self) -> np.ndarray:
        """Indices (T,) int of pads that are taxels (not thermal pads)."""
        return np.array([i for i, k in enumerate(self.kinds) if k is PadKind.TAXEL], dtype=int)

    @property
    def thermal_pads(self) -> np.ndarray:
        return np.array([i for i, k in enumerate(self.kinds) if k is PadKind.THERMAL], dtype=int)

    @property
    def pitch_m(self) -> float:
        """The distance between neighbouring taxel centres, metres: the shortest distance
        between two taxels of the module."""
        taxels = self.offsets_m[self.taxel_pads]
        gaps = np.linalg.norm(taxels[:, None] - taxels[None], axis=2)
        return float(gaps[gaps > 0].min())

    @property
    def taxel_radius_m(self) -> float:
        """A taxel pad's radius, metres (the largest of the module's taxels)."""
        return float(self.radii_gui[self.taxel_pads].max() * self.gui_unit_m)

    @property
    def offsets_m(self) -> np.ndarray:
        """(12, 2) pad offsets in metres on the robot, from the module's reference point."""
        return self.offsets_gui * self.gui_unit_m

    def placed_gui(self, x: float, y: float, orientation_deg: float, mirror: bool) -> np.ndarray:
        """(12, 2) pad centres in layout (GUI) coordinates, as skinGui places them.

        ``mirror`` flips x of the offsets before the counter-clockwise rotation.
        """
        return placed_offsets(self.offsets_gui, orientation_deg, mirror) + np.array([x, y])


def placed_offsets(offsets: np.ndarray, orientation_deg: float, mirror: bool) -> np.ndarray:
    """Mirror (flip x) then rotate counter-clockwise by ``orientation_deg`` (N, 2) offsets."""
    offsets = np.array(offsets, dtype=float)
    if mirror:
        offsets[:, 0] = -offsets[:, 0]
    a = np.radians(orientation_deg)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return offsets @ R.T


_T, _H = PadKind.TAXEL, PadKind.THERMAL

TRIANGLE_10PAD = ModuleGeometry(
    name="triangle_10pad",
    offsets_gui=np.array(
        [
            [6.43000, 0.00000],
            [9.64575, -5.57075],
            [3.21550, -5.57075],
            [0.00000, 0.00000],
            [-3.21550, -5.57075],
            [-9.64575, -5.57075],
            [-6.40750, -3.69100],
            [-6.43000, 0.00000],
            [-3.21550, 5.57075],
            [0.00000, 11.13850],
            [0.00000, 7.41375],
            [3.21550, 5.57075],
        ]
    ),
    kinds=(_T, _T, _T, _T, _T, _T, _H, _T, _T, _T, _H, _T),
    radii_gui=np.array([2.2, 2.2, 2.2, 2.2, 2.2, 2.2, 1.1, 2.2, 2.2, 2.2, 1.1, 2.2]),
    outline_gui=np.array([[-13.75, -8.125], [13.75, -8.125], [0.0, 15.75]]),
    centre_pad=3,
)

# The older module (sensor type "triangle"): 12 taxels, no thermal pads. Its pad 3 sits
# 2.89 GUI units below the reference point; ids still use pad 3 as the module's centre taxel.
TRIANGLE_12PAD = ModuleGeometry(
    name="triangle",
    offsets_gui=np.array(
        [
            [7.50000, -1.44338],
            [10.00000, -5.77350],
            [5.00000, -5.77350],
            [0.00000, -2.88675],
            [-5.00000, -5.77350],
            [-10.00000, -5.77350],
            [-7.50000, -1.44338],
            [-2.50000, 1.44338],
            [-2.50000, 7.21688],
            [0.00000, 11.54701],
            [2.50000, 7.21688],
            [2.50000, 1.44338],
        ]
    ),
    kinds=(_T,) * 12,
    radii_gui=np.full(12, 2.0),
    outline_gui=np.array([[-15.0, -8.66], [15.0, -8.66], [0.0, 17.32]]),
    centre_pad=3,
)

MODULE_GEOMETRIES: dict[str, ModuleGeometry] = {g.name: g for g in (TRIANGLE_10PAD, TRIANGLE_12PAD)}


def taxel_id(module_id: int, pad: int) -> int:
    return module_id * PADS_PER_MODULE + pad


def split_taxel_id(taxel: int) -> tuple[int, int]:
    """(module_id, pad) of a taxel id."""
    return divmod(int(taxel), PADS_PER_MODULE)
