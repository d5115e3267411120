"""Twin jobs: render a capture folder with ``truth.json`` (the cutout datasets are the
training recipe's, ``skincal.recipe.cutouts``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skincal.capture.folder import write_capture
from skincal.errors import SkincalError
from skincal.synth.parts import load_part
from skincal.synth.twin import Variant, parse_resolution, render_capture

__all__ = ["Variant", "parse_resolution", "synth_capture"]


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


def synth_capture(
    out: Path,
    part: str = "demo",
    ini: Path | None = None,
    positions: Path | None = None,
    model_source: str | None = None,
    robot: str | None = None,
    urdf: Path | None = None,
    link: str | None = None,
    views: int = 3,
    resolution: tuple[int, int] = (1280, 720),
    seed: int = 0,
    style: str = "default",
    variant: Variant = Variant(),
    masks: bool = False,
    write_poses: bool = False,
    markers: int = 0,
    progress=None,
    skin_look: str = "twin",
    wide_look: bool = False,
    camera_errors=None,
) -> dict:
    """Render a capture folder (design.md) plus ``truth.json`` into ``out``; returns truth.
    ``skin_look``: the skin's own look (``synth.skin_looks``), drawn widely with
    ``wide_look``. ``camera_errors``: a ``synth.camera_errors.CameraErrors`` the folder is
    written with (the truth stays the scene's)."""
    from skincal.model.urdf import RobotDescription

    if model_source not in (None, "urdf"):
        raise SkincalError(f"unknown model source '{model_source}' (use urdf)", field="--model")
    needs_robot = part != "demo" or ini is not None
    description = RobotDescription.load(robot=robot, urdf=urdf) if needs_robot else None
    twin_part = load_part(
        part, description, ini=ini, positions=positions, link=link, model_source=model_source
    )
    capture, truth, rendered = render_capture(
        twin_part,
        views,
        resolution,
        seed,
        style,
        variant,
        markers=markers,
        progress=progress,
        skin_look=skin_look,
        wide_look=wide_look,
    )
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
    if masks:
        for index, view in enumerate(rendered):
            extra[f"masks/{index:06d}_taxels.png"] = _mask_png(view.taxel_mask)
    write_capture(capture, out, write_poses=write_poses, jpeg_quality=jpeg, extra=extra)
    return truth
