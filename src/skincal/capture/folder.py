"""The capture folder (design.md): ``intrinsic.json``, ``color/NNNNNN.png``, ``depth/NNNNNN.png``
(16-bit, 0 = no data), optional ``poses.json`` with one ``T_link_cam`` per frame."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skincal.capture.distortion import undistorted
from skincal.capture.images import read_image
from skincal.capture.types import (
    MAX_COEFF,
    N_COEFFS,
    CameraIntrinsics,
    Capture,
    Frame,
    LensDistortion,
)
from skincal.errors import CaptureError
from skincal.validate import (
    check_array,
    check_number,
    check_object,
    check_rigid,
    load_json,
    require,
)

COLOR_SUFFIXES = (".png", ".jpg", ".jpeg")


def _cv2():
    import cv2

    return cv2


# depth units per metre: RealSense writes 1000 (mm) to 10000 (0.1 mm); other sensors stay
# within these decades. Outside them the file's unit is wrong, not the camera.
DEPTH_SCALE_RANGE = (1.0, 1e6)
# a frame whose median depth is outside this range (metres) was read with a wrong depth scale
PLAUSIBLE_DEPTH_M = (0.02, 20.0)
MAX_IMAGE_SIDE = 20_000


def read_intrinsics(path: Path) -> tuple[CameraIntrinsics, LensDistortion | None]:
    """``intrinsic.json``: width and height positive integers, a column-major 3x3 pinhole
    matrix of finite numbers (focal lengths > 0, principal point inside the image, no skew),
    a plausible ``depth_scale``, and the optional lens distortion (``distortion_of``); raises
    ``CaptureError`` naming the file and key."""
    if not path.is_file():
        raise CaptureError("missing intrinsic.json", path=path)
    data = check_object(load_json(path, error=CaptureError), path=path, field="intrinsic.json")
    return pinhole_of(data, path), distortion_of(data, path)


def pinhole_of(data: dict, path: Path) -> CameraIntrinsics:
    """The pinhole camera of ``intrinsic.json``'s document ``data``."""
    size = {
        key: check_number(
            require(data, key, path=path, error=CaptureError),
            path=path,
            field=key,
            error=CaptureError,
            integer=True,
            minimum=1,
            maximum=MAX_IMAGE_SIDE,
        )
        for key in ("width", "height")
    }
    field = "intrinsic_matrix"
    m = require(data, field, path=path, error=CaptureError)
    if not isinstance(m, list) or len(m) != 9:
        raise CaptureError("must be 9 numbers (column-major 3x3)", path=path, field=field)
    m = check_array(m, (9,), path=path, field=field, error=CaptureError)
    fx, fy, cx, cy = m[0], m[4], m[6], m[7]
    if fx <= 0 or fy <= 0:
        raise CaptureError(f"focal lengths must be > 0, got {fx:g}, {fy:g}", path=path, field=field)
    if not (0 <= cx <= size["width"] and 0 <= cy <= size["height"]):
        raise CaptureError(
            f"principal point ({cx:g}, {cy:g}) is outside the "
            f"{size['width']}x{size['height']} image",
            path=path,
            field=field,
        )
    if m[1] != 0 or m[2] != 0 or m[3] != 0 or m[5] != 0 or m[8] != 1:
        raise CaptureError(
            "expected [fx, 0, 0, 0, fy, 0, cx, cy, 1] (column-major, no skew)",
            path=path,
            field=field,
        )
    scale = check_number(
        data.get("depth_scale", 1000.0),
        path=path,
        field="depth_scale",
        error=CaptureError,
        minimum=DEPTH_SCALE_RANGE[0],
        maximum=DEPTH_SCALE_RANGE[1],
    )
    return CameraIntrinsics(size["width"], size["height"], fx, fy, cx, cy, scale)


def distortion_of(data: dict, path: Path) -> LensDistortion | None:
    """``intrinsic.json``'s optional ``"distortion": {"model": ..., "coeffs": [...]}`` (the
    camera SDK's names, ``capture.distortion``); None when absent."""
    if "distortion" not in data:
        return None
    entry = check_object(data["distortion"], path=path, field="distortion", error=CaptureError)
    model = require(entry, "model", path=path, error=CaptureError)
    if model not in N_COEFFS:
        raise CaptureError(
            f"model {json.dumps(model)[:40]} is not one of {', '.join(N_COEFFS)}: undistort "
            "the images first, or give one of these",
            path=path,
            field="distortion.model",
        )
    coeffs = require(entry, "coeffs", path=path, error=CaptureError)
    n = N_COEFFS[model]
    if model == "kannala_brandt4" and isinstance(coeffs, list) and len(coeffs) == 5:
        coeffs = coeffs[:4] if coeffs[4] == 0 else coeffs  # RealSense pads the fifth with 0
    coeffs = check_array(coeffs, (n,), path=path, field="distortion.coeffs", error=CaptureError)
    if np.abs(coeffs).max() > MAX_COEFF:
        raise CaptureError(
            f"a coefficient above {MAX_COEFF:g} is not a camera lens's",
            path=path,
            field="distortion.coeffs",
        )
    return LensDistortion(model, tuple(float(c) for c in coeffs))


def read_poses(path: Path, n_frames: int) -> list[np.ndarray]:
    """``poses.json``: ``{"T_link_cam": [4x4, ...]}``, one finite rigid transform per frame."""
    data = check_object(load_json(path, error=CaptureError), path=path, field="T_link_cam")
    poses = require(data, "T_link_cam", path=path, error=CaptureError)
    if not isinstance(poses, list) or len(poses) != n_frames:
        got = f"{len(poses)} poses" if isinstance(poses, list) else "not a list"
        raise CaptureError(f"{got} for {n_frames} frames", path=path, field="T_link_cam")
    return [
        check_rigid(T, path=path, field=f"T_link_cam[{index}]", error=CaptureError)
        for index, T in enumerate(poses)
    ]


def _paired(colors: list[Path], depths: list[Path], root: Path) -> list[tuple[Path, Path]]:
    """Colour and depth images paired by file name (stem); any name without its pair is an
    error, so frames are never matched by position alone."""
    by_stem = {p.stem: p for p in depths}
    if len(by_stem) != len(depths) or len({p.stem for p in colors}) != len(colors):
        raise CaptureError("two images share a frame name (e.g. .png and .jpg)", path=root)
    unpaired = [p for p in colors if p.stem not in by_stem]
    if unpaired:
        raise CaptureError(
            f"colour image has no depth image of the same name (depth/{unpaired[0].stem}.png)",
            path=unpaired[0],
        )
    extra = sorted(set(by_stem) - {p.stem for p in colors})
    if extra:
        raise CaptureError(
            "depth image has no colour image of the same name", path=by_stem[extra[0]]
        )
    return [(p, by_stem[p.stem]) for p in colors]


def check_depth_scale(depth_m: np.ndarray, depth_path: Path, scale: float) -> None:
    """A frame's median valid depth must be a plausible distance to the skin (metres)."""
    valid = depth_m[depth_m > 0]
    if not len(valid):
        return  # a frame without depth is the lift's concern, not a unit error
    median = float(np.median(valid))
    low, high = PLAUSIBLE_DEPTH_M
    if not low <= median <= high:
        raise CaptureError(
            f"median depth {median:.3g} m with depth_scale {scale:g} (units per metre) is not "
            f"a distance to skin ({low:g}-{high:g} m): is depth_scale right?",
            path=depth_path,
            field="depth_scale",
        )


def _image_files(folder: Path, suffixes) -> list[Path]:
    return (
        sorted(p for p in folder.iterdir() if p.suffix.lower() in suffixes)
        if folder.is_dir()
        else []
    )


def read_capture(path: str | Path, undistort: bool = True) -> Capture:
    """Read a capture folder; raises ``CaptureError`` naming the file and what is wrong.

    With a lens distortion in ``intrinsic.json`` the frames are resampled onto the pinhole
    camera of its matrix (``capture.distortion.undistorted``), unless ``undistort`` is False
    (the raw frames, with ``Capture.distortion`` set)."""
    cv2 = _cv2()
    root = Path(path)
    if not root.is_dir():
        raise CaptureError("capture folder not found", path=root)
    intrinsics, distortion = read_intrinsics(root / "intrinsic.json")
    colors = _image_files(root / "color", COLOR_SUFFIXES)
    depths = _image_files(root / "depth", (".png",))
    if not colors:
        raise CaptureError("no colour images in color/", path=root / "color")
    if not depths:
        raise CaptureError(
            "no depth images in depth/: skincal needs aligned depth", path=root / "depth"
        )
    pairs = _paired(colors, depths, root)
    poses = None
    if (root / "poses.json").exists():
        poses = read_poses(root / "poses.json", len(pairs))
    frames = []
    size = (intrinsics.height, intrinsics.width)
    for index, (color_path, depth_path) in enumerate(pairs):
        bgr = read_image(color_path, cv2.IMREAD_COLOR)
        raw = read_image(depth_path, cv2.IMREAD_UNCHANGED)
        if raw.dtype != np.uint16 or raw.ndim != 2:
            raise CaptureError(
                f"depth must be 16-bit single channel, got {raw.dtype} x "
                f"{1 if raw.ndim == 2 else raw.shape[2]}",
                path=depth_path,
            )
        for image, image_path in ((bgr, color_path), (raw, depth_path)):
            if image.shape[:2] != size:
                raise CaptureError(
                    f"image is {image.shape[1]}x{image.shape[0]}, intrinsic.json "
                    f"says {size[1]}x{size[0]}",
                    path=image_path,
                )
        depth_m = raw.astype(np.float32) / intrinsics.depth_scale
        check_depth_scale(depth_m, depth_path, intrinsics.depth_scale)
        T = None if poses is None else poses[index]
        frames.append(Frame(bgr[:, :, ::-1].copy(), depth_m, color_path.stem, T))
    capture = Capture(intrinsics, frames, str(root), distortion)
    return undistorted(capture) if undistort else capture


def write_capture(
    capture: Capture,
    out: str | Path,
    write_poses: bool = False,
    jpeg_quality: int | None = None,
    extra: dict[str, bytes] | None = None,
) -> Path:
    """Write a capture folder atomically (a temporary folder beside ``out``, then a rename).

    ``extra``: more files (relative path -> bytes) to include, e.g. ``truth.json``.
    An existing ``out`` is replaced only once the new one is complete.
    """
    from skincal.fileio import staged_folder

    cv2 = _cv2()
    out = Path(out)
    with staged_folder(out) as tmp:
        (tmp / "color").mkdir()
        (tmp / "depth").mkdir()
        intrinsics = capture.intrinsics.to_json()
        if capture.distortion is not None:
            intrinsics["distortion"] = capture.distortion.to_json()
        (tmp / "intrinsic.json").write_text(json.dumps(intrinsics, indent=2))
        scale = capture.intrinsics.depth_scale
        for index, frame in enumerate(capture.frames):
            name = f"{index:06d}"
            bgr = np.ascontiguousarray(frame.color[:, :, ::-1])
            if jpeg_quality is None:
                cv2.imwrite(str(tmp / "color" / f"{name}.png"), bgr)
            else:
                cv2.imwrite(
                    str(tmp / "color" / f"{name}.jpg"),
                    bgr,
                    [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)],
                )
            raw = np.clip(np.round(frame.depth * scale), 0, 65535).astype(np.uint16)
            cv2.imwrite(str(tmp / "depth" / f"{name}.png"), raw)
        if write_poses:
            poses = [np.asarray(f.T_link_cam).tolist() for f in capture.frames]
            (tmp / "poses.json").write_text(json.dumps({"T_link_cam": poses}))
        for relative, data in (extra or {}).items():
            target = tmp / relative
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
    return out
