"""Lens distortion: raw images of a known lens, read from a capture folder, come back pinhole.

Disks are drawn at known pixels of a pinhole image; the raw image a lens with known
coefficients would take of it is made by sampling the pinhole image at the undistorted
position of every raw pixel; the folder written with the coefficients must read back with
every disk where it was drawn."""

import cv2
import numpy as np
import pytest

from skincal.capture import CameraIntrinsics, Capture, Frame, read_capture, write_capture
from skincal.capture.distortion import _brown_conrady
from skincal.capture.types import LensDistortion
from skincal.errors import CaptureError

K = CameraIntrinsics(320, 240, 260.0, 262.0, 161.0, 118.5, 1000.0)
CENTRES = np.array([(u, v) for u in range(30, 300, 45) for v in range(25, 230, 45)], float)
LENSES = {
    "brown_conrady": (-0.25, 0.08, 0.001, -0.0005, 0.0),
    "inverse_brown_conrady": (0.12, -0.03, 0.001, 0.0005, 0.0),
    "kannala_brandt4": (0.1, -0.02, 0.005, 0.0),
}


def pinhole_image() -> np.ndarray:
    image = np.zeros((K.height, K.width, 3), np.uint8)
    for u, v in CENTRES:
        cv2.circle(image, (int(u * 16), int(v * 16)), 4 * 16, (255, 255, 255), -1, cv2.LINE_AA, 4)
    return image


def undistorted_positions(model: str, coeffs) -> np.ndarray:
    """(H, W, 2) float32: the pinhole pixel each raw pixel of the lens sees."""
    u, v = np.meshgrid(np.arange(K.width, dtype=float), np.arange(K.height, dtype=float))
    raw = np.stack([u, v], -1).reshape(-1, 1, 2)
    D = np.array(coeffs, float)
    if model == "brown_conrady":
        out = cv2.undistortPoints(raw, K.K, D, P=K.K)
    elif model == "kannala_brandt4":
        out = cv2.fisheye.undistortPoints(raw, K.K, D, P=K.K)
    else:  # the coefficients take distorted to undistorted directly
        x, y = (raw[..., 0] - K.cx) / K.fx, (raw[..., 1] - K.cy) / K.fy
        gx, gy = _brown_conrady(x, y, tuple(coeffs))
        out = np.stack([gx * K.fx + K.cx, gy * K.fy + K.cy], -1)
    return out.reshape(K.height, K.width, 2).astype(np.float32)


def raw_capture(folder, model, coeffs):
    where = undistorted_positions(model, coeffs)
    color = cv2.remap(pinhole_image(), where[..., 0], where[..., 1], cv2.INTER_LINEAR)
    depth = np.full((K.height, K.width), 0.4, np.float32)
    frames = [Frame(color, depth, "000000", None)]
    write_capture(Capture(K, frames, "", LensDistortion(model, coeffs)), folder)
    return folder


def disk_centres(color: np.ndarray) -> np.ndarray:
    """(N, 2) intensity-weighted centres of the bright disks."""
    weight = color[:, :, 0].astype(float)
    n, labels = cv2.connectedComponents((weight > 10).astype(np.uint8))
    v, u = np.mgrid[: weight.shape[0], : weight.shape[1]]
    centres = []
    for label in range(1, n):
        w = weight * (labels == label)
        if w.sum() > 20 * 255:
            centres.append(((w * u).sum() / w.sum(), (w * v).sum() / w.sum()))
    return np.array(centres)


def nearest_error(found: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(CENTRES[:, None] - found[None], axis=-1)
    return d.min(axis=1)


def test_the_disks_are_measured_to_a_few_hundredths_of_a_pixel():
    assert nearest_error(disk_centres(pinhole_image())).max() < 0.03


@pytest.mark.parametrize("model", sorted(LENSES))
def test_raw_images_of_a_known_lens_read_back_pinhole(tmp_path, model):
    folder = raw_capture(tmp_path / "capture", model, LENSES[model])
    raw = read_capture(folder, undistort=False)
    assert raw.distortion == LensDistortion(model, LENSES[model])
    assert nearest_error(disk_centres(raw.frames[0].color)).max() > 2.0  # the lens matters
    capture = read_capture(folder)
    assert capture.distortion is None
    found = disk_centres(capture.frames[0].color)
    assert len(found) == len(CENTRES)
    assert nearest_error(found).max() < 0.15  # pixels, after two bilinear resamplings
    depth = capture.frames[0].depth
    assert np.allclose(depth[depth > 0], 0.4) and (depth > 0).mean() > 0.9


def test_no_distortion_reads_as_before_and_bad_entries_are_named(tmp_path):
    import json

    folder = raw_capture(tmp_path / "capture", "brown_conrady", LENSES["brown_conrady"])
    data = json.loads((folder / "intrinsic.json").read_text())
    for entry, message in (
        ({"model": "ftheta", "coeffs": [0.1] * 5}, "field 'distortion.model'"),
        ({"model": "brown_conrady", "coeffs": [0.1] * 4}, "field 'distortion.coeffs'"),
        ({"model": "brown_conrady", "coeffs": [50.0, 0, 0, 0, 0]}, "above 10"),
        ({"coeffs": [0.0] * 5}, "missing key 'model'"),
    ):
        data["distortion"] = entry
        (folder / "intrinsic.json").write_text(json.dumps(data))
        with pytest.raises(CaptureError, match=message):
            read_capture(folder)
    del data["distortion"]
    (folder / "intrinsic.json").write_text(json.dumps(data))
    plain = read_capture(folder)
    assert plain.distortion is None and plain.intrinsics == K
