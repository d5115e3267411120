"""Anchor by fiducial markers: ArUco markers fixed on the link at positions known in its frame
(e.g. probed with a motion-capture system), seen in the views.

Each marker's centre (the mean of its four detected corners) is lifted to 3D on the depth of
its own flat square, brought into the fused frame by its view's registration and averaged
over views; three or more markers seen give ``T_link_ref`` by a rigid fit to the known
centres. The markers file: CSV ``marker_id,x,y,z`` in metres in the link frame, one row per
marker (dictionary ``DICT_4X4_50``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skincal.anchor.result import AnchorResult
from skincal.errors import SkincalError
from skincal.fileio import read_points_csv
from skincal.geometry.fit import fit_rigid

DICTIONARY = "DICT_4X4_50"
MIN_MARKERS = 3


def read_markers(path: str | Path) -> dict[int, np.ndarray]:
    """Marker id -> (3,) centre in the link frame, metres, from a ``marker_id,x,y,z`` CSV."""
    path = Path(path)
    if not path.is_file():
        raise SkincalError("markers file not found", path=path, field="--markers")
    markers = {k: np.array(v) for k, v in read_points_csv(path, "marker_id").items()}
    if len(markers) < MIN_MARKERS:
        raise SkincalError(
            f"{len(markers)} marker(s) listed; the anchor needs at least {MIN_MARKERS}",
            path=path,
            field="--markers",
        )
    return markers


def detect_markers(color: np.ndarray):
    """ArUco markers in an RGB image: ids (K,) int, centres (K, 2) pixels, corners (K, 4, 2);
    none found: empty arrays of those shapes."""
    import cv2

    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, DICTIONARY))
    detector = cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters())
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(color, cv2.COLOR_RGB2GRAY))
    if ids is None or len(ids) == 0:
        return np.zeros(0, int), np.zeros((0, 2)), np.zeros((0, 4, 2))
    corners = np.array([c.reshape(4, 2) for c in corners], float)
    return ids.ravel().astype(int), corners.mean(axis=1), corners


def anchor_by_markers(
    observed_ref: dict[int, list[np.ndarray]], known_link: dict[int, np.ndarray]
) -> AnchorResult:
    """``observed_ref``: marker id -> its centres seen in the fused frame (one per view);
    ``known_link``: marker id -> centre in the link frame. Falsy with a reason when fewer
    than three known markers were seen."""
    common = sorted(m for m in observed_ref if m in known_link and observed_ref[m])
    unknown = sorted(m for m in observed_ref if m not in known_link)
    if len(common) < MIN_MARKERS:
        seen = ", ".join(map(str, sorted(observed_ref))) or "none"
        extra = f" (seen but not in the file: {unknown})" if unknown else ""
        return AnchorResult(
            np.eye(4),
            "markers",
            False,
            np.inf,
            len(common),
            f"{len(common)} of the file's markers seen (ids seen: {seen}){extra}; the anchor "
            f"needs {MIN_MARKERS}: show more markers to the camera",
        )
    source = np.array([np.mean(observed_ref[m], axis=0) for m in common])
    target = np.array([known_link[m] for m in common])
    fit = fit_rigid(source, target)
    note = f"markers not in the file: {unknown}" if unknown else ""
    return AnchorResult(fit.transform, "markers", True, fit.rms, len(common), "", note)


def anchor_markers(evidence) -> AnchorResult:
    """The markers anchor on an ``anchor.plan.AnchorEvidence``."""
    return anchor_by_markers(evidence.markers_seen_ref, evidence.markers_link or {})


def markers_seen(frames, T_ref_cams: list, intrinsics) -> dict[int, list[np.ndarray]]:
    """Marker id -> its centres (3,) in the fused frame, one per registered view it is seen
    in: detected in each frame's colour (``frames``: ``capture.types.Frame``), lifted on its
    own square's depth, moved by that view's ``T_ref_cam`` (4, 4; None: left out)."""
    from skincal.recon.lift import lift_detections

    seen: dict[int, list] = {}
    for frame, T in zip(frames, T_ref_cams, strict=True):
        if T is None:
            continue
        ids, centres, _ = detect_markers(frame.color)
        for marker, centre in zip(ids, centres, strict=True):
            # one at a time: a centre without depth under it is dropped, and its id with it
            lifted = lift_detections(centre[None], frame.depth, intrinsics, radius_m=6e-3)
            if len(lifted):
                seen.setdefault(int(marker), []).append(T[:3, :3] @ lifted.points[0] + T[:3, 3])
    return seen
