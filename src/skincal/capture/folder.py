"""The capture folder (design.md): ``intrinsic.json``, ``color/NNNNNN.png``, ``depth/NNNNNN.png``
(16-bit, 0 = no data), optional ``poses.json`` with one ``T_link_cam`` per frame."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

from skincal.capture.types import CameraIntrinsics, Capture, Frame
from skincal.errors import CaptureError

COLOR_SUFFIXES = (".png", ".jpg", ".jpeg")


def _cv2():
    import cv2

    return cv2


def read_intrinsics(path: Path) -> CameraIntrinsics:
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise CaptureError("missing intrinsic.json", path=path) from None
    except json.JSONDecodeError as exc:
        raise CaptureError(f"not valid JSON ({exc.msg}, line {exc.lineno})", path=path) from None
    for key in ("width", "height", "intrinsic_matrix"):
        if key not in data:
            raise CaptureError(f"missing key '{key}'", path=path, field=key)
    m = data["intrinsic_matrix"]
    if not isinstance(m, list) or len(m) != 9:
        raise CaptureError(
            "must be 9 numbers (column-major 3x3)", path=path, field="intrinsic_matrix"
        )
    scale = float(data.get("depth_scale", 1000.0))
    if scale <= 0:
        raise CaptureError("must be > 0", path=path, field="depth_scale")
    return CameraIntrinsics(
        int(data["width"]),
        int(data["height"]),
        float(m[0]),
        float(m[4]),
        float(m[6]),
        float(m[7]),
        scale,
    )


def _image_files(folder: Path, suffixes) -> list[Path]:
    return (
        sorted(p for p in folder.iterdir() if p.suffix.lower() in suffixes)
        if folder.is_dir()
        else []
    )


def read_capture(path: str | Path) -> Capture:
    """Read a capture folder; raises ``CaptureError`` naming the file and what is wrong."""
    cv2 = _cv2()
    root = Path(path)
    if not root.is_dir():
        raise CaptureError("capture folder not found", path=root)
    intrinsics = read_intrinsics(root / "intrinsic.json")
    colors = _image_files(root / "color", COLOR_SUFFIXES)
    depths = _image_files(root / "depth", (".png",))
    if not colors:
        raise CaptureError("no colour images in color/", path=root / "color")
    if not depths:
        raise CaptureError(
            "no depth images in depth/: skincal needs aligned depth", path=root / "depth"
        )
    if len(colors) != len(depths):
        raise CaptureError(
            f"{len(colors)} colour images but {len(depths)} depth images", path=root, field="depth"
        )
    poses = None
    if (root / "poses.json").exists():
        try:
            poses = json.loads((root / "poses.json").read_text())["T_link_cam"]
        except (json.JSONDecodeError, KeyError, TypeError):
            raise CaptureError(
                'expected {"T_link_cam": [4x4, ...]}', path=root / "poses.json", field="T_link_cam"
            ) from None
        if len(poses) != len(colors):
            raise CaptureError(
                f"{len(poses)} poses for {len(colors)} frames",
                path=root / "poses.json",
                field="T_link_cam",
            )
    frames = []
    size = (intrinsics.height, intrinsics.width)
    for index, (color_path, depth_path) in enumerate(zip(colors, depths, strict=True)):
        bgr = cv2.imread(str(color_path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise CaptureError("cannot read image", path=color_path)
        raw = cv2.imread(str(depth_path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise CaptureError("cannot read image", path=depth_path)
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
        T = None if poses is None else np.asarray(poses[index], dtype=float)
        frames.append(
            Frame(
                bgr[:, :, ::-1].copy(),
                raw.astype(np.float32) / intrinsics.depth_scale,
                color_path.stem,
                T,
            )
        )
    return Capture(intrinsics, frames, str(root))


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
    cv2 = _cv2()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        (tmp / "color").mkdir()
        (tmp / "depth").mkdir()
        (tmp / "intrinsic.json").write_text(json.dumps(capture.intrinsics.to_json(), indent=2))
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
        for p in tmp.rglob("*"):
            p.chmod(0o755 if p.is_dir() else 0o644)
        tmp.chmod(0o755)
        if out.exists():
            backup = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
            backup.rmdir()
            out.rename(backup)
            tmp.rename(out)
            shutil.rmtree(backup)
        else:
            tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out
