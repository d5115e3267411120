"""Twin jobs: render a capture folder with ``truth.json`` (the cutout datasets are the
training recipe's, ``skincal.recipe.cutouts``)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from skincal.capture.folder import write_capture
from skincal.errors import SkincalError
from skincal.synth.parts import load_part
from skincal.synth.twin import RenderSettings, Variant, parse_resolution, render_capture

if TYPE_CHECKING:
    from skincal.synth.camera_errors import CameraErrors

__all__ = ["RenderSettings", "SynthCaptureRequest", "Variant", "parse_resolution", "synth_capture"]


def _mask_png(mask: np.ndarray) -> bytes:
    import cv2

    ok, data = cv2.imencode(".png", (mask + 1).astype(np.uint16))  # 0 = no taxel, else id + 1
    return data.tobytes()


def camera_errors_of(
    depth_scale_error: float,
    depth_shift: str,
    focal_error: float,
    lens: str | None,
    undeclared_lens: bool,
    depth_warp_mm: float = 0.0,
    seed: int = 0,
):
    """The ``synth.camera_errors.CameraErrors`` of ``synth capture``'s options (``DU,DV`` and
    ``K1,K2,P1,P2,K3`` as text)."""
    from skincal.synth.camera_errors import CameraErrors, parse_numbers

    return CameraErrors(
        depth_scale_error,
        tuple(parse_numbers(depth_shift, 2, "--depth-shift")),
        focal_error,
        None if lens is None else tuple(parse_numbers(lens, 5, "--lens")),
        not undeclared_lens,
        depth_warp_mm,
        seed,
    )


@dataclass(frozen=True)
class SynthCaptureRequest:
    """What ``skincal synth capture`` was asked for: the capture folder ``out`` (design.md)
    with ``truth.json``, of the named ``part`` or of a custom one (its layout ``ini`` and the
    taxels of ``link``: from ``positions``, or from the module frames of the robot's URDF with
    ``model_source="urdf"``), rendered as ``render`` says. ``masks``:
    ``masks/NNNNNN_taxels.png`` per frame too (taxel id + 1, 0: no taxel); ``write_poses``:
    ``poses.json`` too (the known camera poses); ``camera_errors``: a
    ``synth.camera_errors.CameraErrors``, what a real camera gets wrong, applied to the folder
    written (the truth stays the scene's). ``robot`` or ``urdf``: the robot's description
    (default the iCub's), not read for the named demo part."""

    out: Path
    part: str = "demo"
    ini: Path | None = None
    positions: Path | None = None
    link: str | None = None
    model_source: str | None = None
    render: RenderSettings = RenderSettings()
    masks: bool = False
    write_poses: bool = False
    camera_errors: CameraErrors | None = None
    robot: str | None = None
    urdf: Path | None = None

    @property
    def needs_robot(self) -> bool:
        return self.part != "demo" or self.ini is not None


def synth_capture(request: SynthCaptureRequest, progress=None) -> dict:
    """Render ``request``'s capture folder plus ``truth.json``; returns the truth.
    ``progress(description, done, total)`` is told of each view rendered."""
    from skincal.model.urdf import RobotDescription

    model_source = request.model_source
    if model_source not in (None, "urdf"):
        raise SkincalError(f"unknown model source '{model_source}' (use urdf)", field="--model")
    description = None
    if request.needs_robot:
        description = RobotDescription.load(robot=request.robot, urdf=request.urdf)
    twin_part = load_part(
        request.part,
        description,
        ini=request.ini,
        positions=request.positions,
        link=request.link,
        model_source=model_source,
    )
    capture, truth, rendered = render_capture(twin_part, request.render, progress=progress)
    camera_errors = request.camera_errors
    if camera_errors is not None:
        from skincal.synth.camera_errors import with_camera_errors

        capture = with_camera_errors(capture, camera_errors)
        truth["camera_errors"] = camera_errors.to_json()
    jpeg = truth["look"]["jpeg_quality"]
    extra = {"truth.json": json.dumps(truth, indent=1).encode()}
    if truth["markers"]:
        # what a motion-capture probe would give: the markers' centres in the link frame
        rows = ["marker_id,x,y,z"] + [
            f"{m['id']},{m['p_link'][0]:.6f},{m['p_link'][1]:.6f},{m['p_link'][2]:.6f}"
            for m in truth["markers"]
        ]
        extra["markers.csv"] = ("\n".join(rows) + "\n").encode()
    if request.masks:
        for index, view in enumerate(rendered):
            extra[f"masks/{index:06d}_taxels.png"] = _mask_png(view.taxel_mask)
    write_capture(
        capture, request.out, write_poses=request.write_poses, jpeg_quality=jpeg, extra=extra
    )
    return truth
