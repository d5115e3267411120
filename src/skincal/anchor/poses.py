"""Anchor by known camera poses (``poses.json``): the fused frame is the reference view's
camera, whose pose in the link frame is known."""

from __future__ import annotations

import numpy as np

from skincal.anchor.result import AnchorResult


def anchor_by_poses(T_link_cams: list, T_ref_cams: list, reference: int) -> AnchorResult:
    """``T_link_ref`` from the reference view's known pose; the residual is how far the other
    views' registered poses put the skin from their known poses (at 0.4 m along the axis)."""
    if any(T is None for T in T_link_cams):
        missing = [i for i, T in enumerate(T_link_cams) if T is None]
        return AnchorResult(
            np.eye(4), "known poses", False, np.inf, 0, f"no pose for frames {missing}"
        )
    T_link_ref = np.asarray(T_link_cams[reference], float) @ np.linalg.inv(T_ref_cams[reference])
    probe = np.array([0.0, 0.0, 0.4, 1.0])
    errors = [
        np.linalg.norm((T_link_ref @ T_ref_cam @ probe - np.asarray(T_link_cam) @ probe)[:3])
        for T_link_cam, T_ref_cam in zip(T_link_cams, T_ref_cams, strict=True)
        if T_ref_cam is not None
    ]
    return AnchorResult(
        T_link_ref, "known poses", True, float(np.sqrt(np.mean(np.square(errors)))), len(errors)
    )


def anchor_poses(evidence) -> AnchorResult:
    """The known-poses anchor on an ``anchor.plan.AnchorEvidence``."""
    return anchor_by_poses(evidence.T_link_cams, evidence.T_ref_cams, evidence.reference)
