"""The ``*.taxels.csv`` sidecar written next to every positions file (design.md, Outputs)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from skincal.fileio import atomic_write_text
from skincal.model.skin_model import SkinModel

SIDECAR_COLUMNS = (
    "taxel_id",
    "module_id",
    "x",
    "y",
    "z",
    "nx",
    "ny",
    "nz",
    "n_views",
    "std_mm",
    "confidence",
    "source",
)


def sidecar_path(positions_path: str | Path) -> Path:
    """``FILE.txt`` -> ``FILE.taxels.csv``."""
    path = Path(positions_path)
    return path.with_name(path.stem + ".taxels.csv")


def sidecar_text(model: SkinModel) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=SIDECAR_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in model.sidecar_rows():
        for key in ("x", "y", "z", "nx", "ny", "nz"):
            row[key] = f"{row[key]:.6f}"
        row["std_mm"] = "" if row["std_mm"] != row["std_mm"] else f"{row['std_mm']:.3f}"
        row["confidence"] = f"{row['confidence']:.2f}"
        writer.writerow(row)
    return buffer.getvalue()


def write_sidecar(model: SkinModel, positions_path: str | Path, protect=()) -> Path:
    return atomic_write_text(sidecar_path(positions_path), sidecar_text(model), protect=protect)
