"""``SkinModel``: every pad of a skin part with its id, position, normal and provenance.

Positions are ``(N, 3) float64`` metres in ``frame`` (a link frame, or ``"layout"`` for a flat
2D model at z = 0); normals are outward unit vectors. Thermal pads are kept and flagged
(``thermal``) but are never reported as taxels. ``placements`` holds one ``ModulePlacement`` per
module: its pose and how it was obtained.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from skincal.model.findings import Finding
from skincal.model.module_geometry import PADS_PER_MODULE
from skincal.model.positions import THERMAL, UNUSED, PositionsFile


@dataclass(frozen=True)
class ModulePlacement:
    """How one module was placed.

    ``T_frame_module`` (4, 4): module frame (origin at the reference point, z = outward normal,
    x = the pad offsets' x axis) in the model's frame. ``method`` says how the in-plane angle
    was obtained; ``residual_mm`` how far the evidence disagreed; ``confidence`` in [0, 1];
    ``mirrored``: the sources place the pad pattern mirrored seen from outside, which no real
    module is (the layout's mirror flag disagrees with its view of the part).
    """

    module_id: int
    T_frame_module: np.ndarray
    method: str
    confidence: float = 1.0
    residual_mm: float = 0.0
    n_neighbours: int = 0
    mirrored: bool = False


@dataclass(frozen=True)
class SkinModel:
    frame: str
    taxel_ids: np.ndarray
    module_ids: np.ndarray
    pads: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    thermal: np.ndarray
    sources: np.ndarray
    placements: dict[int, ModulePlacement] = field(default_factory=dict)
    findings: tuple[Finding, ...] = ()
    part: str = ""
    n_views: np.ndarray | None = None  # (N,) int views that measured each pad (calibrations)
    std_m: np.ndarray | None = None  # (N,) spread of those views, metres (NaN: one view)

    def __post_init__(self) -> None:
        n = len(self.taxel_ids)
        for name in ("module_ids", "pads", "thermal", "sources"):
            if len(getattr(self, name)) != n:
                raise ValueError(
                    f"SkinModel.{name} has {len(getattr(self, name))} rows, expected {n}"
                )
        for name in ("positions", "normals"):
            if getattr(self, name).shape != (n, 3):
                raise ValueError(f"SkinModel.{name} must be ({n}, 3)")
        for name in ("n_views", "std_m"):
            value = getattr(self, name)
            if value is not None and len(value) != n:
                raise ValueError(f"SkinModel.{name} has {len(value)} rows, expected {n}")

    @property
    def n_taxels(self) -> int:
        return int((~self.thermal).sum())

    @property
    def modules(self) -> np.ndarray:
        return np.unique(self.module_ids)

    def taxels(self) -> SkinModel:
        """The same model without thermal pads."""
        return self.select(~self.thermal)

    def select(self, mask: np.ndarray) -> SkinModel:
        mask = np.asarray(mask)
        kept = set(np.unique(self.module_ids[mask]).tolist())
        return SkinModel(
            frame=self.frame,
            taxel_ids=self.taxel_ids[mask],
            module_ids=self.module_ids[mask],
            pads=self.pads[mask],
            positions=self.positions[mask],
            normals=self.normals[mask],
            thermal=self.thermal[mask],
            sources=self.sources[mask],
            placements={k: v for k, v in self.placements.items() if k in kept},
            findings=self.findings,
            part=self.part,
            n_views=None if self.n_views is None else self.n_views[mask],
            std_m=None if self.std_m is None else self.std_m[mask],
        )

    def module_rows(self, module_id: int) -> np.ndarray:
        """Row indices of ``module_id``'s pads, ordered by pad index."""
        rows = np.flatnonzero(self.module_ids == module_id)
        return rows[np.argsort(self.pads[rows])]

    def position_of(self, taxel_id: int) -> np.ndarray:
        rows = np.flatnonzero(self.taxel_ids == taxel_id)
        if not len(rows):
            raise KeyError(taxel_id)
        return self.positions[rows[0]]

    def with_findings(self, findings) -> SkinModel:
        return replace(self, findings=tuple(self.findings) + tuple(findings))

    def to_positions_file(self, n_rows: int | None = None, centre_pad: int = 3) -> PositionsFile:
        """The model as a positions file: one row per taxel id, zero rows elsewhere.

        Thermal pads get zero rows and ``-2`` in ``taxel2Repr``, as the robot's files have.
        """
        taxels = ~self.thermal
        needed = int(self.taxel_ids.max()) + 1 if len(self.taxel_ids) else 0
        if n_rows is None:
            n_rows = int(np.ceil(needed / PADS_PER_MODULE) * PADS_PER_MODULE)
        if needed > n_rows:
            raise ValueError(f"taxel id {needed - 1} does not fit in {n_rows} rows")
        positions = np.zeros((n_rows, 3))
        normals = np.zeros((n_rows, 3))
        positions[self.taxel_ids[taxels]] = self.positions[taxels]
        normals[self.taxel_ids[taxels]] = self.normals[taxels]
        repr_ = np.full(n_rows, UNUSED, dtype=int)
        centre_ids = self.module_ids * PADS_PER_MODULE + centre_pad
        repr_[self.taxel_ids] = np.where(self.thermal, THERMAL, centre_ids)
        return PositionsFile(
            name=self.frame,
            spatial_sampling="taxel",
            taxel2repr=repr_,
            positions=positions,
            normals=normals,
        )

    def sidecar_rows(self) -> list[dict]:
        """Rows of the ``.taxels.csv`` sidecar (taxels only), values in metres."""
        rows = []
        for i in np.flatnonzero(~self.thermal):
            module = int(self.module_ids[i])
            placement = self.placements.get(module)
            rows.append(
                {
                    "taxel_id": int(self.taxel_ids[i]),
                    "module_id": module,
                    "x": self.positions[i, 0],
                    "y": self.positions[i, 1],
                    "z": self.positions[i, 2],
                    "nx": self.normals[i, 0],
                    "ny": self.normals[i, 1],
                    "nz": self.normals[i, 2],
                    "n_views": 0 if self.n_views is None else int(self.n_views[i]),
                    "std_mm": float("nan") if self.std_m is None else float(self.std_m[i] * 1e3),
                    "confidence": placement.confidence if placement else 1.0,
                    "source": str(self.sources[i]),
                }
            )
        return rows
