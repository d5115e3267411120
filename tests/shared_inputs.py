"""Inputs several test folders share: a small random capture, the demo part rendered in the
lab style, and the demo part's ``skincal calibrate`` command line (tests/ is on the path
through its conftest.py)."""

from pathlib import Path

import numpy as np

from skincal.capture import CameraIntrinsics, Capture, Frame
from skincal.model.demo import demo_layout_path
from skincal.pipeline.synth_jobs import RenderSettings, SynthCaptureRequest, synth_capture


def small_capture(n: int = 2) -> Capture:
    """``n`` frames of 64 x 48 random colour and depth (0.3-0.5 m), identity poses."""
    rng = np.random.default_rng(0)
    intrinsics = CameraIntrinsics.from_fov(64, 48, 69.0)
    frames = [
        Frame(
            rng.integers(0, 255, (48, 64, 3), dtype=np.uint8),
            rng.uniform(0.3, 0.5, (48, 64)).astype(np.float32),
            f"{i:06d}",
            np.eye(4),
        )
        for i in range(n)
    ]
    return Capture(intrinsics, frames)


def lab_demo_capture(folder: Path, seed: int, views: int = 3, **render) -> Path:
    """The demo part rendered into ``folder``: ``views`` views of 848 x 480 in the lab style,
    poses known; ``render``: more of ``RenderSettings``' fields."""
    settings = RenderSettings(views, (848, 480), seed, "lab", **render)
    synth_capture(SynthCaptureRequest(folder, "demo", render=settings, write_poses=True))
    return folder


def calibrate_demo_args(capture: Path, positions: Path, report: Path, *options: str) -> list[str]:
    """``calibrate CAPTURE --ini <demo layout> --link demo_link OPTIONS... --out POSITIONS
    --report REPORT`` as the arguments of ``skincal``."""
    return [
        "calibrate",
        str(capture),
        "--ini",
        str(demo_layout_path()),
        "--link",
        "demo_link",
        *options,
        "--out",
        str(positions),
        "--report",
        str(report),
    ]
