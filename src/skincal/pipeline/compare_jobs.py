"""The compare job: a calibration against a reference (positions file, ``taxel_id,x,y,z`` CSV
such as taxels probed with a motion-capture system, or a twin's ``truth.json``)."""

from __future__ import annotations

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
    from skincal.validate import check_array, check_number, check_object, load_json, require

    truth = check_object(load_json(path), path=path, field="truth")
    taxels = require(truth, "taxels", path=path)
    if not isinstance(taxels, list):
        raise SkincalError("expected a list of taxels", path=path, field="taxels")
    ids, positions = [], []
    for index, taxel in enumerate(taxels):
        where = f"taxels[{index}]"
        taxel = check_object(taxel, path=path, field=where)
        ids.append(
            check_number(
                require(taxel, "id", path=path), path=path, field=f"{where}.id", integer=True
            )
        )
        positions.append(
            check_array(
                require(taxel, "p_link", path=path), (3,), path=path, field=f"{where}.p_link"
            )
        )
    frame = truth.get("link", "")
    if not isinstance(frame, str):
        raise SkincalError("expected the link's name", path=path, field="link")
    positions = np.array(positions, dtype=float).reshape(-1, 3)
    return TaxelSet(np.array(ids, dtype=int), positions, frame, path), truth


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
    from skincal.validate import check_number, check_object, require

    truth_path = Path(truth_path)
    _, truth = _read_truth(truth_path)
    frames = require(truth, "frames", path=truth_path)
    if not isinstance(frames, list):
        raise SkincalError("expected a list of frames", path=truth_path, field="frames")
    seen = set()
    for index, frame in enumerate(frames):
        visible = require(
            check_object(frame, path=truth_path, field=f"frames[{index}]"),
            "visible",
            path=truth_path,
        )
        if not isinstance(visible, list):
            raise SkincalError("expected a list", path=truth_path, field=f"frames[{index}].visible")
        for entry in visible:
            where = f"frames[{index}].visible"
            entry = check_object(entry, path=truth_path, field=where)
            incidence = check_number(
                require(entry, "incidence_deg", path=truth_path),
                path=truth_path,
                field=f"{where}.incidence_deg",
            )
            if incidence <= MAX_INCIDENCE_DEG:
                seen.add(
                    check_number(
                        require(entry, "id", path=truth_path),
                        path=truth_path,
                        field=f"{where}.id",
                        integer=True,
                    )
                )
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
        from skincal.fileio import published_together
        from skincal.report.compare_report import write_compare_report

        with published_together(report):  # every file of the report, or none
            write_compare_report(comparison, mine, theirs, Path(report), summary)
    return comparison, summary
