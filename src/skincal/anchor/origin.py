"""Anchor by a picked origin module, the last resort (as the thesis did): with no prior, mesh,
markers or poses, the taxels are given in the frame of one module chosen by the user (origin
at its reference point, z its outward normal, x its pads' x axis). It is not the link frame:
whoever uses the file must know the module's pose in the link."""

from __future__ import annotations

import numpy as np

from skincal.anchor.result import AnchorResult


def anchor_by_module(module_id: int, frames_ref: dict[int, np.ndarray]) -> AnchorResult:
    """``frames_ref``: identified module id -> ``T_ref_module`` (4, 4). Falsy with a reason
    when ``module_id`` was not identified."""
    if module_id not in frames_ref:
        known = ", ".join(map(str, sorted(frames_ref))) or "none"
        return AnchorResult(
            np.eye(4),
            f"picked origin (module {module_id})",
            False,
            np.inf,
            0,
            f"module {module_id} was not identified in the views; identified: {known}",
        )
    T_module_ref = np.linalg.inv(frames_ref[module_id])
    return AnchorResult(
        T_module_ref,
        f"picked origin (module {module_id})",
        True,
        0.0,
        1,
        "",
        f"the taxels are in the frame of module {module_id}, not in the link's: transform "
        "them with that module's pose in the link before use",
    )


def anchor_origin(evidence) -> AnchorResult:
    """The picked-origin anchor on an ``anchor.plan.AnchorEvidence``."""
    return anchor_by_module(int(evidence.origin_module), evidence.module_frames_ref)
