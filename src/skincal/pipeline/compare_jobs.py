"""The compare job: a calibration against a reference (positions file, ``taxel_id,x,y,z`` CSV
such as taxels probed with a motion-capture system, or a twin's ``truth.json``)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skincal.errors import PositionsError, SkincalError
from skincal.evaluate.compare import Comparison, compare
from skincal.fileio import read_points_csv

MAX_INCIDENCE_DEG = 60.0


@dataclass(frozen=True)
class TaxelSet:
    """Taxels of one file: ``ids`` (N,) int, ``positions`` (N, 3) metres, ``frame`` (or '')."""

    ids: np.ndarray
    positions: np.ndarray
    frame: str
    path: Path


def _read_truth(path: Path) -> tuple[TaxelSet, dict]:
    try:
        truth = json.loads(path.read_text())
        taxels = truth["taxels"]
        ids = np.array([int(t["id"]) for t in taxels], dtype=int)
        positions = np.array([t["p_link"] for t in taxels], dtype=float).reshape(-1, 3)
        frame = str(truth.get("link", ""))
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise SkincalError(f"not a twin truth file ({exc})", path=path, field="taxels") from None
    return TaxelSet(ids, positions, frame, path), truth


def _read_csv(path: Path) -> TaxelSet:
    points = read_points_csv(path, "taxel_id")
    if not points:
        raise SkincalError("no taxels in the file", path=path, line=2)
    return TaxelSet(np.array(list(points)), np.array(list(points.values()), float), "", path)


def read_taxels(path: str | Path) -> TaxelSet:
    """Taxels of a positions file (used rows), a ``.csv`` or a twin ``truth.json``."""
    from skincal.model.positions import THERMAL, read_positions

    path = Path(path)
    if not path.is_file():
        raise SkincalError("no such file", path=path)
    if path.suffix.lower() == ".json":
        return _read_truth(path)[0]
    if path.suffix.lower() == ".csv":
        return _read_csv(path)
    pf = read_positions(path)
    used = pf.used_rows.copy()
    n = min(len(pf.taxel2repr), len(used))
    used[:n] &= pf.taxel2repr[:n] != THERMAL
    rows = np.flatnonzero(used)
    if not len(rows):
        raise PositionsError(
            "the positions file has no used rows", path=path, field="[calibration]"
        )
    return TaxelSet(rows, pf.positions[rows], pf.name, path)


def visible_ids(truth_path: Path) -> np.ndarray:
    """Ids a twin capture saw (incidence <= 60 degrees in any view), from its truth.json."""
    _, truth = _read_truth(Path(truth_path))
    try:
        seen = {
            int(v["id"])
            for frame in truth["frames"]
            for v in frame["visible"]
            if v["incidence_deg"] <= MAX_INCIDENCE_DEG
        }
    except (KeyError, TypeError):
        raise SkincalError(
            "no frames with visible taxels", path=truth_path, field="frames"
        ) from None
    return np.array(sorted(seen), dtype=int)


def compare_job(
    result: Path, reference: Path, ids_from: Path | None = None, report: Path | None = None
) -> tuple[Comparison, dict]:
    """Compare ``result`` with ``reference``; returns the comparison and its summary dict."""
    mine = read_taxels(result)
    theirs = read_taxels(reference)
    if mine.frame and theirs.frame and mine.frame != theirs.frame:
        raise SkincalError(
            f"the result is in frame '{mine.frame}' but the reference in '{theirs.frame}'",
            path=reference,
            field="name",
        )
    ref_ids, ref_positions = theirs.ids, theirs.positions
    if ids_from is not None:
        keep = np.isin(ref_ids, visible_ids(ids_from))
        ref_ids, ref_positions = ref_ids[keep], ref_positions[keep]
    comparison = compare(mine.ids, mine.positions, ref_ids, ref_positions)
    summary = comparison.summary()
    summary.update(
        result_file=str(result), reference_file=str(reference), frame=mine.frame or theirs.frame
    )
    if report is not None:
        from skincal.report.compare_report import write_compare_report

        write_compare_report(comparison, mine, theirs, Path(report), summary)
    return comparison, summary
