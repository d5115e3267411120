"""Anchor through the prior: the identified pads fitted onto the same ids of the prior."""

from __future__ import annotations

import numpy as np

from skincal.anchor.result import AnchorResult
from skincal.geometry.fit import fit_rigid
from skincal.model.skin_model import SkinModel

TRIM_M = 3.0e-3  # pads farther than this from their prior position: the prior is wrong there
MIN_PADS = 6


def anchor_by_prior(points_ref: np.ndarray, pad_ids: np.ndarray, prior: SkinModel) -> AnchorResult:
    """Rigid fit of identified pads ``points_ref`` (N, 3) with taxel ids ``pad_ids`` (N,) (-1:
    none) onto the prior's positions of those ids, trimmed so that modules the prior has
    wrong (swapped, remounted) do not pull it."""
    row_of = {int(t): i for i, t in enumerate(prior.taxel_ids)}
    pairs = [(i, row_of[int(t)]) for i, t in enumerate(pad_ids) if t >= 0 and int(t) in row_of]
    if len(pairs) < MIN_PADS:
        return AnchorResult(
            np.eye(4),
            "prior",
            False,
            np.inf,
            len(pairs),
            f"only {len(pairs)} identified taxels have a position in the prior (need {MIN_PADS})",
        )
    src = points_ref[[i for i, _ in pairs]]
    dst = prior.positions[[j for _, j in pairs]]
    keep = np.ones(len(src), bool)
    fit = fit_rigid(src, dst)
    for _ in range(5):
        residual = np.linalg.norm(fit.apply(src) - dst, axis=1)
        limit = max(TRIM_M, 3.0 * float(np.median(residual)))
        new = residual < limit
        if new.sum() < MIN_PADS or np.array_equal(new, keep):
            break
        keep = new
        fit = fit_rigid(src[keep], dst[keep])
    residual = np.linalg.norm(fit.apply(src[keep]) - dst[keep], axis=1)
    return AnchorResult(
        fit.transform, "prior", True, float(np.sqrt(np.mean(residual**2))), int(keep.sum())
    )


def anchor_prior(evidence) -> AnchorResult:
    """The prior anchor on an ``anchor.plan.AnchorEvidence``: the identified pads fitted onto
    the prior, then, with the link's mesh, refined so that the observed surface also lies on
    the mesh (``anchor.refine``)."""
    from skincal.anchor.mesh import SKIN_THICKNESS_M
    from skincal.anchor.refine import refine_on_mesh

    prior = evidence.prior
    result = anchor_by_prior(evidence.pads_ref, evidence.pad_ids, prior)
    if not result or evidence.mesh is None:
        return result
    row_of = {int(t): i for i, t in enumerate(prior.taxel_ids)}
    pads = [i for i, t in enumerate(evidence.pad_ids) if int(t) in row_of]
    thickness = evidence.skin_thickness_m
    return refine_on_mesh(
        result,
        evidence.surface_ref,
        evidence.surface_normals_ref,
        evidence.pads_ref[pads],
        prior.positions[[row_of[int(evidence.pad_ids[i])] for i in pads]],
        evidence.mesh,
        SKIN_THICKNESS_M if thickness is None else thickness,
    )
