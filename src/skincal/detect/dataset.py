"""Labelled cutouts: the twin's layout (``labels.csv`` with file,label,kind,scene,split) or the
thesis's (folders of PNGs plus a CSV of file,label; or one folder per class)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skincal.errors import SkincalError

POSITIVE_FOLDERS = ("1", "taxel", "taxels", "positive", "positives")
NEGATIVE_FOLDERS = ("0", "other", "negative", "negatives", "background")
THERMAL_FOLDERS = ("thermal",)


@dataclass
class Cutouts:
    """``images`` (N, h, w, 3) uint8 RGB; ``taxel`` and ``thermal`` (N,) float 0/1;
    ``kind``, ``scene``, ``split`` (N,) str; ``offset`` (N, 2) float32 or None: for a
    verifier's cutouts, the offset (u, v) from the cutout's centre to the nearest pad's centre
    in pad pitches, NaN where no pad is near."""

    images: np.ndarray
    taxel: np.ndarray
    thermal: np.ndarray
    kind: np.ndarray
    scene: np.ndarray
    split: np.ndarray
    offset: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.images)

    def offsets(self) -> np.ndarray:
        """(N, 2) float32: ``offset``, or NaN throughout when there is none."""
        if self.offset is None:
            return np.full((len(self), 2), np.nan, np.float32)
        return self.offset

    def subset(self, mask) -> Cutouts:
        return Cutouts(
            self.images[mask],
            self.taxel[mask],
            self.thermal[mask],
            self.kind[mask],
            self.scene[mask],
            self.split[mask],
            None if self.offset is None else self.offset[mask],
        )

    @classmethod
    def concatenate(cls, parts: list[Cutouts]) -> Cutouts:
        fields = ("images", "taxel", "thermal", "kind", "scene", "split")
        labelled = any(p.offset is not None for p in parts)
        return cls(
            *(np.concatenate([getattr(p, f) for p in parts]) for f in fields),
            np.concatenate([p.offsets() for p in parts]) if labelled else None,
        )


def _read(path: Path) -> np.ndarray:
    import cv2

    from skincal.capture.images import read_image

    return read_image(path, cv2.IMREAD_COLOR)[:, :, ::-1]


def load_cutouts(folder: str | Path, labels: str | Path | None = None) -> Cutouts:
    """Cutouts from ``folder``: its ``labels.csv`` (or ``labels``), else class sub-folders."""
    folder = Path(folder)
    if not folder.is_dir():
        raise SkincalError("cutout folder not found", path=folder)
    csv_path = Path(labels) if labels else folder / "labels.csv"
    images, taxel, thermal, kind, scene, split = [], [], [], [], [], []
    if csv_path.exists():
        from skincal.validate import csv_rows, parse_number, read_text

        for line, row in csv_rows(read_text(csv_path), csv_path, ("file", "label")):
            value = parse_number(
                row["label"], path=csv_path, field="label", line=line, minimum=0.0, maximum=1.0
            )
            images.append(_read(folder / row["file"]))
            row_kind = row.get("kind") or ("taxel" if value >= 0.5 else "other")
            taxel.append(value)
            thermal.append(float(row_kind == "thermal"))
            kind.append(row_kind)
            scene.append(row.get("scene") or Path(row["file"]).parent.name)
            split.append(row.get("split") or "train")
    else:
        for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
            name = sub.name.lower()
            if name in POSITIVE_FOLDERS:
                label, row_kind = 1.0, "taxel"
            elif name in THERMAL_FOLDERS:
                label, row_kind = 0.0, "thermal"
            elif name in NEGATIVE_FOLDERS:
                label, row_kind = 0.0, "other"
            else:
                continue
            for path in sorted(sub.glob("*.png")) + sorted(sub.glob("*.jpg")):
                images.append(_read(path))
                taxel.append(label)
                thermal.append(float(row_kind == "thermal"))
                kind.append(row_kind)
                scene.append(folder.name)
                split.append("train")
    if not images:
        raise SkincalError("no cutouts found (labels.csv, or folders 1/ and 0/)", path=folder)
    shapes = {im.shape for im in images}
    if len(shapes) != 1:
        raise SkincalError(f"cutouts differ in size: {sorted(shapes)}", path=folder)
    return Cutouts(
        np.stack(images),
        np.array(taxel, np.float32),
        np.array(thermal, np.float32),
        np.array(kind),
        np.array(scene),
        np.array(split),
    )
