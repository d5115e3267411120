"""Picking the origin module by hand (``calibrate --pick-origin``): the reference view with the
identified modules' ids; a click on a module makes it the origin."""

from __future__ import annotations

import numpy as np

from skincal.errors import SkincalError


def module_pixels(capture, reference: int, identification):
    """(ids (M,), pixels (M, 2)) of identified module centres in the reference view."""
    ids, centres = [], []
    for identity in identification.identities:
        if identity.module_id >= 0:
            ids.append(identity.module_id)
            centres.append(identification.T_ref_module(identity.index)[:3, 3])
    if not ids:
        return np.zeros(0, int), np.zeros((0, 2))
    return np.array(ids), capture.intrinsics.project(np.array(centres))


def pick_origin_module(
    capture, reference, registrations, identification
) -> int:  # pragma: no cover
    """The click loop (needs a display and an OpenCV build with GUI support)."""
    import cv2

    from skincal.report.calibration_report import view_overlay

    ids, uv = module_pixels(capture, reference, identification)
    frame = capture.frames[reference]
    from skincal.detect.detector import Detections
    from skincal.detect.labelling import open_click_window

    image = view_overlay(frame.color, Detections.empty(), uv, ids)
    window = "skincal: click the origin module (q to cancel)"
    open_click_window(
        window,
        "picking needs a display and opencv-python with GUI support; give "
        "--origin-module ID instead (the ids are in the report's views)",
        field="--pick-origin",
    )
    chosen: list[int] = []

    def on_mouse(event, x, y, flags, param):
        if event == cv2.EVENT_LBUTTONDOWN and len(uv):
            chosen.append(int(ids[np.argmin(np.linalg.norm(uv - [x, y], axis=1))]))

    cv2.setMouseCallback(window, on_mouse)
    while not chosen:
        cv2.imshow(window, image)
        if cv2.waitKey(20) & 0xFF == ord("q"):
            break
    cv2.destroyAllWindows()
    if not chosen:
        raise SkincalError("no origin module picked", field="--pick-origin")
    return chosen[0]
