"""Detections as CSV files, one per frame (``NNNNNN.csv``, header ``u,v`` plus optional
``score,kind``): what ``skincal detect`` writes and ``skincal calibrate --detections DIR``
reads, for hand labels, another detector, or tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skincal.detect.detector import Detections
from skincal.errors import CaptureError

KINDS = ("taxel", "thermal")


def read_detections(path: str | Path, width: int | None = None, height: int | None = None):
    """``Detections`` of one CSV file; with ``width`` and ``height``, every point must lie in
    the image. Raises ``CaptureError`` naming the file, line and field of the first bad
    value; a file with the header alone is no detections."""
    from skincal.validate import csv_rows, parse_number, read_text

    path = Path(path)
    if not path.is_file():
        raise CaptureError("no detections file for this frame", path=path)
    text = read_text(path, error=CaptureError)
    uv, score, kind = [], [], []
    for line, row in csv_rows(text, path, ("u", "v"), error=CaptureError):
        values = [
            parse_number(row[name], path=path, field=name, line=line, error=CaptureError)
            for name in ("u", "v") + (("score",) if "score" in row else ())
        ]
        u, v = values[:2]
        if (
            width is not None
            and height is not None
            and not (-0.5 <= u <= width - 0.5 and -0.5 <= v <= height - 0.5)
        ):
            raise CaptureError(
                f"({u:g}, {v:g}) is outside the {width}x{height} image",
                path=path,
                line=line,
                field="u" if not -0.5 <= u <= width - 0.5 else "v",
            )
        k = row.get("kind", "taxel") or "taxel"
        if k not in KINDS:
            raise CaptureError(
                f"kind '{k}' is not {' or '.join(KINDS)}", path=path, line=line, field="kind"
            )
        uv.append((u, v))
        score.append(values[2] if len(values) > 2 else 1.0)
        kind.append(k)
    if not uv:
        return Detections.empty()
    return Detections(np.array(uv, float), np.array(score, float), np.array(kind, dtype="<U7"))


def detections_folder(folder: str | Path, capture):
    """Detections brought by the user (``DIR/NNNNNN.csv``, NNNNNN the frame's index) as
    ``detect.detector.FrameDetections`` for ``calibrate``: every frame's file is read and
    checked first, so a bad one stops the job before any work."""
    from skincal.detect.detector import FrameDetections

    folder = Path(folder)
    if not folder.is_dir():
        raise CaptureError("the detections folder does not exist", path=folder)
    k = capture.intrinsics
    return FrameDetections(
        [f.color for f in capture.frames],
        [
            read_detections(folder / f"{index:06d}.csv", k.width, k.height)
            for index in range(len(capture.frames))
        ],
    )
