"""Per-taxel comparison of a calibration with a reference.

Absolute error is in the common link frame; shape error is what remains after the best rigid
fit of the result onto the reference (trimmed, so that a few wrong ids do not pull it), i.e.
the calibration's own geometry whatever its anchoring; an id is wrong when its shape error is
above half the pad pitch (it sits on another pad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skincal.geometry.fit import fit_rigid
from skincal.model.module_geometry import PADS_PER_MODULE, TRIANGLE_10PAD

HALF_PITCH_M = 0.5 * float(
    np.sort(np.linalg.norm(TRIANGLE_10PAD.offsets_m - TRIANGLE_10PAD.offsets_m[3], axis=1))[1]
)


@dataclass(frozen=True)
class Comparison:
    """``taxel_ids`` (K,) ids in both; ``error_m`` (K,) absolute distances, metres;
    ``shape_error_m`` (K,) after the best rigid fit ``T_reference_result``; ``wrong_id`` (K,);
    ``reference_ids`` the ids the reference has (coverage denominator); ``missing`` ids of the
    reference without a result; ``extra`` result ids the reference lacks."""

    taxel_ids: np.ndarray
    error_m: np.ndarray
    shape_error_m: np.ndarray
    wrong_id: np.ndarray
    T_reference_result: np.ndarray
    reference_ids: np.ndarray
    missing: np.ndarray
    extra: np.ndarray

    @property
    def coverage(self) -> float:
        return len(self.taxel_ids) / max(len(self.reference_ids), 1)

    def summary(self) -> dict:
        """Numbers in millimetres (as printed), fractions in [0, 1]."""

        def stats(e):
            if not len(e):
                return {"mean_mm": None, "median_mm": None, "p95_mm": None, "max_mm": None}
            e = e * 1e3
            return {
                "mean_mm": float(e.mean()),
                "median_mm": float(np.median(e)),
                "p95_mm": float(np.percentile(e, 95)),
                "max_mm": float(e.max()),
            }

        return {
            "compared": int(len(self.taxel_ids)),
            "reference": int(len(self.reference_ids)),
            "coverage": self.coverage,
            "absolute": stats(self.error_m),
            "shape": stats(self.shape_error_m),
            "wrong_ids": int(self.wrong_id.sum()),
            "wrong_id_fraction": float(self.wrong_id.mean()) if len(self.wrong_id) else 0.0,
            "missing": int(len(self.missing)),
            "extra": int(len(self.extra)),
        }

    def per_module(self) -> list[dict]:
        rows = []
        modules = self.taxel_ids // PADS_PER_MODULE
        for m in np.unique(modules):
            mine = modules == m
            rows.append(
                {
                    "module": int(m),
                    "taxels": int(mine.sum()),
                    "mean_mm": float(self.error_m[mine].mean() * 1e3),
                    "max_mm": float(self.error_m[mine].max() * 1e3),
                    "shape_mean_mm": float(self.shape_error_m[mine].mean() * 1e3),
                    "wrong_ids": int(self.wrong_id[mine].sum()),
                }
            )
        return rows


def compare(
    result_ids: np.ndarray,
    result_positions: np.ndarray,
    reference_ids: np.ndarray,
    reference_positions: np.ndarray,
) -> Comparison:
    """Compare result taxels (ids (N,), positions (N, 3) metres) with reference ones."""
    result_ids = np.asarray(result_ids, int)
    reference_ids = np.asarray(reference_ids, int)
    common, i_res, i_ref = np.intersect1d(result_ids, reference_ids, return_indices=True)
    a = np.asarray(result_positions, float)[i_res]
    b = np.asarray(reference_positions, float)[i_ref]
    error = np.linalg.norm(a - b, axis=1)
    T = np.eye(4)
    shape = error.copy()
    if len(common) >= 3:
        keep = np.ones(len(common), bool)
        for _ in range(5):
            fit = fit_rigid(a[keep], b[keep])
            shape = np.linalg.norm(fit.apply(a) - b, axis=1)
            new = shape < max(HALF_PITCH_M, 3 * float(np.median(shape)))
            if new.sum() < 3 or np.array_equal(new, keep):
                break
            keep = new
        T = fit.transform
    return Comparison(
        common,
        error,
        shape,
        shape > HALF_PITCH_M,
        T,
        reference_ids,
        np.setdiff1d(reference_ids, result_ids),
        np.setdiff1d(result_ids, reference_ids),
    )
