"""A calibration logged for the rerun viewer (``calibrate --rerun FILE.rrd``; optional extra
``pip install 'skincal[rerun]'``): every view's colour, depth and detections at its registered
camera pose, and the calibrated taxels with their normals, all in the link frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skincal.errors import SkincalError
from skincal.result import Calibration


def write_rerun(calibration: Calibration, capture, path: str | Path) -> Path:
    """Write ``path`` (.rrd); open it with ``rerun FILE.rrd``."""
    try:
        import rerun as rr
    except ImportError:
        raise SkincalError(
            "--rerun needs the rerun SDK: pip install 'skincal[rerun]'", field="--rerun"
        ) from None
    path = Path(path)
    if path.suffix != ".rrd":
        raise SkincalError("the rerun recording must end in .rrd", path=path, field="--rerun")
    path.parent.mkdir(parents=True, exist_ok=True)
    from skincal.fileio import temporary_path

    tmp = temporary_path(path)  # removed by the next run's cleanup if this one is killed
    recording = rr.RecordingStream("skincal")
    recording.save(str(tmp))
    model = calibration.model
    taxels = ~model.thermal
    colours = np.where(
        (model.sources[taxels] == "measured")[:, None], [40, 200, 80], [230, 160, 30]
    )
    recording.log(
        "link/taxels",
        rr.Points3D(
            model.positions[taxels],
            colors=colours.astype(np.uint8),
            radii=1.0e-3,
            labels=[str(t) for t in model.taxel_ids[taxels]],
        ),
        static=True,
    )
    recording.log(
        "link/normals",
        rr.Arrows3D(origins=model.positions[taxels], vectors=model.normals[taxels] * 4e-3),
        static=True,
    )
    T_link_ref = calibration.anchor.T_link_ref
    k = capture.intrinsics
    for index, (frame, detections, registration) in enumerate(
        zip(capture.frames, calibration.detections, calibration.registrations, strict=True)
    ):
        if not registration:
            continue
        recording.set_time("view", sequence=index)
        T_link_cam = T_link_ref @ registration.T_ref_cam
        camera = f"link/camera_{index}"
        recording.log(
            camera, rr.Transform3D(translation=T_link_cam[:3, 3], mat3x3=T_link_cam[:3, :3])
        )
        recording.log(camera, rr.Pinhole(image_from_camera=k.K, width=k.width, height=k.height))
        recording.log(f"{camera}/color", rr.Image(frame.color))
        recording.log(f"{camera}/depth", rr.DepthImage(frame.depth, meter=1.0))
        recording.log(
            f"{camera}/color/detections",
            rr.Points2D(
                detections.uv,
                colors=np.where(
                    (detections.kind == "taxel")[:, None], [60, 255, 60], [255, 140, 0]
                ).astype(np.uint8),
                radii=3.0,
            ),
        )
    recording.flush()
    del recording  # closes the file
    tmp.replace(path)
    return path
