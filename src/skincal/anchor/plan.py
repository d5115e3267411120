"""Which anchor a calibration uses, and running it: the one place that resolves ``auto`` and
says what the chosen anchor needs, and one call shape for every anchor,
``(AnchorEvidence) -> AnchorResult``.

Frames: ``ref`` is the fused frame (the reference view's camera), ``link`` the link's,
``cam`` a view's camera; every array is in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skincal.anchor.result import AnchorResult
from skincal.errors import CaptureError, SkincalError

ANCHOR_CHOICES = ("auto", "markers", "prior", "mesh", "poses", "origin")
# ``auto``: the first anchor the calibration has the inputs for; the mesh needs only the
# robot's URDF, so it comes last
AUTO_ORDER = ("origin", "markers", "prior", "poses", "mesh")


@dataclass(frozen=True)
class AnchorInputs:
    """What the user gave that an anchor can rest on: a prior model (``--prior``), markers on
    the link (``--markers``), an origin module (``--origin-module`` or ``--pick-origin``),
    camera poses for every frame (``poses.json``)."""

    prior: bool = False
    markers: bool = False
    origin: bool = False
    poses: bool = False


# anchor -> (the input it needs, the error class, the message, the option to name)
_NEEDS = {
    "prior": ("prior", SkincalError, "--anchor prior needs --prior", "--anchor"),
    "markers": ("markers", SkincalError, "--anchor markers needs --markers FILE.csv", "--markers"),
    "origin": (
        "origin",
        SkincalError,
        "--anchor origin needs --pick-origin or --origin-module",
        "--anchor",
    ),
    "poses": (
        "poses",
        CaptureError,
        "--anchor poses needs poses.json in the capture",
        "poses.json",
    ),
}


@dataclass(frozen=True)
class AnchorPlan:
    """The anchor chosen: ``method`` one of ``AUTO_ORDER``."""

    method: str

    @property
    def needs_mesh(self) -> bool:
        """The link's CAD mesh is the anchor (a URDF must be loaded)."""
        return self.method == "mesh"

    @property
    def places_views_by_poses(self) -> bool:
        """The views are placed by their known poses, not registered on the images."""
        return self.method == "poses"


def plan_anchor(requested: str, inputs: AnchorInputs) -> AnchorPlan:
    """The anchor ``requested`` (one of ``ANCHOR_CHOICES``) with ``auto`` resolved over
    ``AUTO_ORDER``; raises a ``SkincalError`` naming the option when the requested anchor
    lacks its input."""
    if requested not in ANCHOR_CHOICES:
        raise SkincalError(
            f"unknown anchor '{requested}'; use {', '.join(ANCHOR_CHOICES)}", field="--anchor"
        )
    if requested == "auto":
        return AnchorPlan(next(m for m in AUTO_ORDER if m == "mesh" or getattr(inputs, m)))
    if requested in _NEEDS:
        needed, error, message, option = _NEEDS[requested]
        if not getattr(inputs, needed):
            raise error(message, field=option)
    return AnchorPlan(requested)


@dataclass(frozen=True)
class AnchorEvidence:
    """Everything an anchor may rest on, in the fused frame ``ref``.

    ``pads_ref`` (N, 3) fused pads, ``kind`` (N,) 'taxel' | 'thermal', ``pad_ids`` (N,) their
    identified taxel ids (-1: none); ``surface_ref``, ``surface_normals_ref`` (M, 3) the
    observed skin surface; ``mesh`` the link's CAD mesh (trimesh, link frame) or None and
    ``skin_thickness_m`` the skin above it; ``prior`` a ``SkinModel`` in the link frame or
    None; ``markers_seen_ref`` marker id -> its centres seen (one (3,) per view) and
    ``markers_link`` marker id -> (3,) known centre; ``module_frames_ref`` identified module
    id -> ``T_ref_module`` (4, 4) and ``origin_module`` the one picked; ``T_link_cams`` and
    ``T_ref_cams`` per view (4, 4) or None (no pose, not registered), ``reference`` the
    reference view."""

    pads_ref: np.ndarray
    kind: np.ndarray
    pad_ids: np.ndarray
    surface_ref: np.ndarray
    surface_normals_ref: np.ndarray
    mesh: object = None
    skin_thickness_m: float | None = None
    prior: object = None
    markers_seen_ref: dict = field(default_factory=dict)
    markers_link: dict | None = None
    module_frames_ref: dict = field(default_factory=dict)
    origin_module: int | None = None
    T_link_cams: list = field(default_factory=list)
    T_ref_cams: list = field(default_factory=list)
    reference: int = 0


def run_anchor(method: str, evidence: AnchorEvidence) -> AnchorResult:
    """The anchor ``method`` (``AUTO_ORDER``) on ``evidence``: falsy with a reason when it
    failed; a ``SkincalError`` when an input it needs is missing."""
    from skincal.anchor import markers, mesh, origin, poses, prior

    anchors = {
        "prior": prior.anchor_prior,
        "markers": markers.anchor_markers,
        "mesh": mesh.anchor_mesh,
        "poses": poses.anchor_poses,
        "origin": origin.anchor_origin,
    }
    return anchors[method](evidence)
