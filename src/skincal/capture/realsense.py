"""Intel RealSense cameras and recordings: live capture, playback of recordings, and writing
recordings (used to test the playback path without hardware).

pyrealsense2 is an optional extra (``pip install skincal[realsense]``), imported here only.
Recordings: librealsense >= 2.56 records rosbag2 (``.db3``); older versions wrote ROS1 ``.bag``
files, which it still plays back. Both are read the same way, not in real time, so no frame is
dropped. Depth is aligned to colour unless the recording already is (same intrinsics, identity
extrinsics), because aligning an aligned stream only punches holes in it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skincal.capture.types import CameraIntrinsics, Capture, Frame, LensDistortion
from skincal.errors import CaptureError

RECORDING_SUFFIXES = (".bag", ".db3")


def _rs():
    try:
        import pyrealsense2 as rs
    except ImportError:
        raise CaptureError(
            "RealSense support needs pyrealsense2: pip install 'skincal[realsense]'",
            field="--realsense",
        ) from None
    return rs


@dataclass(frozen=True)
class DepthFilters:
    """librealsense post-processing applied to depth before alignment (the SDK's order)."""

    spatial: bool = True
    temporal: bool = True
    hole_filling: bool = False

    @classmethod
    def parse(cls, text: str) -> DepthFilters:
        """'spatial,temporal,holes' (any subset), 'none' for raw depth."""
        names = {t.strip() for t in text.split(",") if t.strip()}
        unknown = names - {"spatial", "temporal", "holes", "none"}
        if unknown:
            raise CaptureError(
                f"unknown depth filter(s) {sorted(unknown)}; use spatial, temporal, holes or none",
                field="--filters",
            )
        return cls("spatial" in names, "temporal" in names, "holes" in names)

    def build(self, rs) -> list:
        chain = []
        if self.spatial:
            chain.append(rs.spatial_filter())
        if self.temporal:
            chain.append(rs.temporal_filter())
        if self.hole_filling:
            chain.append(rs.hole_filling_filter())
        return chain


def _intrinsics(profile, depth_scale: float) -> CameraIntrinsics:
    i = profile.as_video_stream_profile().get_intrinsics()
    return CameraIntrinsics(i.width, i.height, i.fx, i.fy, i.ppx, i.ppy, depth_scale)


def _distortion(profile) -> LensDistortion:
    """The stream's lens model and coefficients as the SDK reports them (``rs2_intrinsics``);
    aligned depth shares the colour stream's."""
    i = profile.as_video_stream_profile().get_intrinsics()
    return LensDistortion(str(i.model).split(".")[-1], tuple(float(c) for c in i.coeffs))


def _already_aligned(depth_profile, color_profile) -> bool:
    d = depth_profile.as_video_stream_profile().get_intrinsics()
    c = color_profile.as_video_stream_profile().get_intrinsics()
    same = (d.width, d.height) == (c.width, c.height) and np.allclose(
        [d.fx, d.fy, d.ppx, d.ppy], [c.fx, c.fy, c.ppx, c.ppy], atol=1e-3
    )
    if not same:
        return False
    try:
        extrinsics = depth_profile.get_extrinsics_to(color_profile)
    except RuntimeError:
        return False
    return np.allclose(extrinsics.rotation, np.eye(3).ravel(), atol=1e-6) and np.allclose(
        extrinsics.translation, 0.0, atol=1e-6
    )


def sharpness(color: np.ndarray) -> float:
    """Variance of the Laplacian of the grey image: higher is sharper (motion blur lowers it)."""
    import cv2

    grey = cv2.cvtColor(color, cv2.COLOR_RGB2GRAY)
    return float(cv2.Laplacian(grey, cv2.CV_64F).var())


def _frames_of(pipe, align, filters, timeout_ms: int):
    """(timestamp_ms, colour RGB, depth uint16) for every frameset the pipeline gives."""
    while True:
        ok, frameset = pipe.try_wait_for_frames(timeout_ms)
        if not ok:
            return
        if not frameset.get_depth_frame() or not frameset.get_color_frame():
            continue
        # post-processing on the frameset, before alignment (the SDK's order), so that the
        # aligned depth is the filtered one
        for f in filters:
            frameset = f.process(frameset).as_frameset()
        if align is not None:
            frameset = align.process(frameset)
        depth, color = frameset.get_depth_frame(), frameset.get_color_frame()
        rgb = np.asanyarray(color.get_data()).copy()
        yield color.get_timestamp(), rgb, np.asanyarray(depth.get_data()).copy()


def _color_rgb(rgb: np.ndarray, fmt: str) -> np.ndarray:
    return rgb[:, :, ::-1].copy() if fmt == "bgr8" else rgb


def read_recording(
    path: str | Path,
    every: int = 1,
    sharpest_per_second: bool = False,
    max_frames: int | None = None,
    filters: DepthFilters = DepthFilters(spatial=False, temporal=False),
) -> Capture:
    """Frames of a RealSense recording: every ``every``-th, or the sharpest of each second."""
    rs = _rs()
    path = Path(path)
    if not path.is_file():
        raise CaptureError("recording not found", path=path)
    if every < 1:
        raise CaptureError("must be at least 1", field="--every")
    pipe = rs.pipeline()
    config = rs.config()
    try:
        config.enable_device_from_file(str(path), repeat_playback=False)
        profile = pipe.start(config)
    except RuntimeError as exc:
        raise CaptureError(f"not a RealSense recording ({exc})", path=path) from None
    try:
        playback = profile.get_device().as_playback()
        playback.set_real_time(False)
        streams = {s.stream_type(): s for s in profile.get_streams()}
        if rs.stream.depth not in streams:
            raise CaptureError("the recording has no depth stream", path=path, field="depth")
        if rs.stream.color not in streams:
            raise CaptureError("the recording has no colour stream", path=path, field="color")
        depth_profile, color_profile = streams[rs.stream.depth], streams[rs.stream.color]
        depth_units = _depth_units(profile.get_device())
        intrinsics = _intrinsics(color_profile, 1.0 / depth_units)
        fmt = str(color_profile.format()).split(".")[-1]
        align = (
            None if _already_aligned(depth_profile, color_profile) else rs.align(rs.stream.color)
        )
        chosen: list[tuple[float, np.ndarray, np.ndarray]] = []
        buckets: dict[int, tuple[float, float, np.ndarray, np.ndarray]] = {}
        for index, (stamp, rgb, raw) in enumerate(_frames_of(pipe, align, filters.build(rs), 3000)):
            rgb = _color_rgb(rgb, fmt)
            if sharpest_per_second:
                second = int(stamp // 1000.0)
                score = sharpness(rgb)
                if second not in buckets or score > buckets[second][0]:
                    buckets[second] = (score, stamp, rgb, raw)
            elif index % every == 0:
                chosen.append((stamp, rgb, raw))
            if max_frames and len(chosen) >= max_frames:
                break
    finally:
        pipe.stop()
    if sharpest_per_second:
        chosen = [(s, c, d) for _, s, c, d in (buckets[k] for k in sorted(buckets))]
        chosen = chosen[:max_frames] if max_frames else chosen
    if not chosen:
        raise CaptureError("no frames with both colour and depth in the recording", path=path)
    frames = [
        Frame(rgb, raw.astype(np.float32) * depth_units, f"{k:06d}")
        for k, (_, rgb, raw) in enumerate(chosen)
    ]
    return Capture(intrinsics, frames, str(path), _distortion(color_profile))


def _depth_units(device) -> float:
    rs = _rs()
    for sensor in device.query_sensors():
        if sensor.supports(rs.option.depth_units):
            return float(sensor.get_option(rs.option.depth_units))
    return 0.001  # librealsense's default: millimetres


def write_recording(capture: Capture, path: str | Path, fps: int = 30) -> Path:
    """Write ``capture`` as a RealSense recording through a software device and the SDK's
    recorder (depth already aligned: same intrinsics, identity extrinsics). Frames are one
    second apart. The file is complete when this returns."""
    rs = _rs()
    path = Path(path)
    if path.suffix != ".db3":
        raise CaptureError("librealsense records rosbag2: the file must end in .db3", path=path)
    k = capture.intrinsics
    w, h = k.width, k.height

    def intrinsics():
        i = rs.intrinsics()
        i.width, i.height, i.fx, i.fy, i.ppx, i.ppy = w, h, k.fx, k.fy, k.cx, k.cy
        i.model, i.coeffs = rs.distortion.none, [0.0] * 5
        return i

    def stream(kind, uid, bpp, fmt):
        s = rs.video_stream()
        s.type, s.index, s.uid, s.width, s.height = kind, 0, uid, w, h
        s.fps, s.bpp, s.fmt, s.intrinsics = fps, bpp, fmt, intrinsics()
        return s

    device = rs.software_device()
    depth_sensor = device.add_sensor("Stereo Module")
    color_sensor = device.add_sensor("RGB Camera")
    depth_profile = depth_sensor.add_video_stream(stream(rs.stream.depth, 0, 2, rs.format.z16))
    color_profile = color_sensor.add_video_stream(stream(rs.stream.color, 1, 3, rs.format.rgb8))
    depth_sensor.add_read_only_option(rs.option.depth_units, 1.0 / k.depth_scale)
    identity = rs.extrinsics()
    identity.rotation, identity.translation = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], [0.0, 0, 0]
    depth_profile.register_extrinsics_to(color_profile, identity)
    path.parent.mkdir(parents=True, exist_ok=True)
    recorder = rs.recorder(str(path), device)
    depth_sensor.open(depth_profile)
    color_sensor.open(color_profile)
    sink = rs.syncer()
    depth_sensor.start(sink)
    color_sensor.start(sink)
    try:
        for index, frame in enumerate(capture.frames):
            depth = np.round(frame.depth * k.depth_scale).clip(0, 65535).astype(np.uint16)
            for sensor, profile, pixels, bpp in (
                (depth_sensor, depth_profile, np.ascontiguousarray(depth), 2),
                (color_sensor, color_profile, np.ascontiguousarray(frame.color), 3),
            ):
                f = rs.software_video_frame()
                f.pixels, f.stride, f.bpp = pixels, w * bpp, bpp
                f.timestamp, f.frame_number = index * 1000.0, index
                f.domain = rs.timestamp_domain.hardware_clock
                f.profile = profile.as_video_stream_profile()
                sensor.on_video_frame(f)
            time.sleep(0.02)  # let the recorder's queue take the frame
    finally:
        depth_sensor.stop()
        color_sensor.stop()
        depth_sensor.close()
        color_sensor.close()
        del recorder  # flushes and closes the file
    return path


def record_live(
    serial: str | None = None,
    resolution: tuple[int, int] = (1280, 720),
    fps: int = 30,
    shots: int = 3,
    interval_s: float = 2.0,
    preview: bool = True,
    filters: DepthFilters = DepthFilters(),
    warmup_frames: int = 30,
) -> Capture:
    """Snapshots from a live camera, depth aligned to colour.

    With ``preview`` an OpenCV window shows the stream: SPACE takes a snapshot, ESC or q ends.
    Without it (headless), ``shots`` snapshots are taken ``interval_s`` apart."""
    rs = _rs()
    context = rs.context()
    devices = list(context.query_devices())
    if not devices:
        raise CaptureError(
            "no RealSense camera found: is it plugged in (a USB 3 port, the cable in fully)? "
            "`rs-enumerate-devices` lists what librealsense sees",
            field="--realsense",
        )
    serials = [d.get_info(rs.camera_info.serial_number) for d in devices]
    if serial is not None and serial not in serials:
        raise CaptureError(
            f"no camera with serial {serial}; connected: {', '.join(serials)}", field="--serial"
        )
    w, h = resolution
    config = rs.config()
    if serial is not None:
        config.enable_device(serial)
    config.enable_stream(rs.stream.depth, w, h, rs.format.z16, fps)
    config.enable_stream(rs.stream.color, w, h, rs.format.rgb8, fps)
    pipe = rs.pipeline(context)
    try:
        profile = pipe.start(config)
    except RuntimeError as exc:
        raise CaptureError(
            f"the camera cannot stream {w}x{h} at {fps} fps ({exc})", field="--resolution"
        ) from None
    snapshots = []
    try:
        depth_units = _depth_units(profile.get_device())
        intrinsics = _intrinsics(profile.get_stream(rs.stream.color), 1.0 / depth_units)
        align = rs.align(rs.stream.color)
        chain = filters.build(rs)
        stream = _frames_of(pipe, align, chain, 5000)
        for _ in range(warmup_frames):  # auto-exposure settles
            next(stream, None)
        last = time.monotonic()
        for _, rgb, raw in stream:
            if preview:
                key = _show(rgb, raw, len(snapshots))
                if key in (27, ord("q")):
                    break
                take = key == ord(" ")
            else:
                take = time.monotonic() - last >= interval_s
            if take:
                snapshots.append((rgb, raw))
                last = time.monotonic()
            if not preview and len(snapshots) >= shots:
                break
    finally:
        pipe.stop()
        if preview:
            import cv2

            cv2.destroyAllWindows()
    if not snapshots:
        raise CaptureError("no snapshot taken", field="--shots")
    frames = [
        Frame(rgb, raw.astype(np.float32) * depth_units, f"{k:06d}")
        for k, (rgb, raw) in enumerate(snapshots)
    ]
    distortion = _distortion(profile.get_stream(rs.stream.color))
    return Capture(intrinsics, frames, f"realsense:{serial or serials[0]}", distortion)


def _show(rgb: np.ndarray, raw: np.ndarray, taken: int) -> int:
    import cv2

    try:
        cv2.namedWindow("skincal capture", cv2.WINDOW_NORMAL)
    except cv2.error as exc:
        raise CaptureError(
            "the preview needs a display and opencv-python with GUI support; use "
            "--no-preview for timed snapshots",
            field="--no-preview",
        ) from exc
    depth = cv2.applyColorMap(cv2.convertScaleAbs(raw, alpha=255.0 / 1500.0), cv2.COLORMAP_JET)
    view = np.hstack([rgb[:, :, ::-1], depth])
    cv2.putText(
        view,
        f"SPACE: snapshot ({taken} taken)   ESC/q: done",
        (20, 40),
        cv2.FONT_HERSHEY_SIMPLEX,
        1.0,
        (255, 255, 255),
        2,
    )
    cv2.imshow("skincal capture", view)
    return cv2.waitKey(1) & 0xFF
