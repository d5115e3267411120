"""Sensor models: the colour camera and a RealSense D435-like depth camera.

Depth: RMS noise z^2 * subpixel / (f_px * baseline) (subpixel 0.08, baseline 50 mm), spatially
correlated; a smooth low-frequency distortion of a fraction of a millimetre; holes at grazing
incidence and on saturated glare; flying pixels at silhouettes; 1 mm quantisation.
Colour: exposure, a camera response curve, blur, shot and read noise, optional JPEG.
"""

from __future__ import annotations

import numpy as np

SUBPIXEL = 0.08
BASELINE_M = 0.050
DEPTH_STEP_M = 1e-3  # depth_scale 1000
GRAZING_HOLE_DEG = (72.0, 84.0)  # hole probability ramps from 0 to 1 between these
FLYING_JUMP_M = 0.015


def depth_rms_m(z: np.ndarray, f_px: float) -> np.ndarray:
    return z**2 * SUBPIXEL / (f_px * BASELINE_M)


def depth_sensor(
    z: np.ndarray,
    incidence_deg: np.ndarray,
    saturated: np.ndarray,
    f_px: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Measured depth (H, W) float32 metres (0 = no data) from true depth ``z`` (H, W)."""
    import cv2

    h, w = z.shape
    valid = np.isfinite(z) & (z > 0.1) & (z < 6.0)
    z = np.where(valid, z, 0.0)
    # correlated noise: blurred white noise rescaled to unit variance
    white = rng.standard_normal((h, w)).astype(np.float32)
    correlated = cv2.GaussianBlur(white, (0, 0), 1.2)
    correlated /= max(float(correlated.std()), 1e-6)
    noisy = z + depth_rms_m(z, f_px) * correlated
    # smooth distortion: a few long waves across the image, growing with z^2
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    distortion = np.zeros((h, w), np.float32)
    for _ in range(3):
        a, b, phase = rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(0, 2 * np.pi)
        distortion += np.sin(2 * np.pi * (a * u / w + b * v / h) + phase)
    amplitude = rng.uniform(0.1e-3, 0.5e-3)
    noisy += amplitude * distortion / 3.0 * (z / 0.4) ** 2
    # flying pixels: at depth jumps, some pixels take a depth between the two surfaces
    zmax = cv2.dilate(z.astype(np.float32), np.ones((3, 3), np.uint8))
    zmin = -cv2.dilate(-np.where(valid, z, 1e3).astype(np.float32), np.ones((3, 3), np.uint8))
    edge = valid & ((zmax - zmin) > FLYING_JUMP_M) & (zmin < 1e2)
    fly = edge & (rng.random((h, w)) < 0.5)
    noisy[fly] = zmin[fly] + rng.random(int(fly.sum())) * (zmax[fly] - zmin[fly])
    # holes
    lo, hi = GRAZING_HOLE_DEG
    p_hole = np.clip((incidence_deg - lo) / (hi - lo), 0.0, 1.0)
    holes = rng.random((h, w)) < p_hole
    holes |= saturated & (rng.random((h, w)) < 0.8)
    holes |= rng.random((h, w)) < 0.002
    noisy[~valid | holes] = 0.0
    return (np.round(noisy / DEPTH_STEP_M) * DEPTH_STEP_M).astype(np.float32)


def color_sensor(radiance: np.ndarray, look, rng: np.random.Generator) -> np.ndarray:
    """8-bit RGB (H, W, 3) from linear radiance (H, W, 3)."""
    import cv2

    exposed = np.clip(radiance * look.exposure, 0.0, None)
    # filmic-ish response: linear toe, soft shoulder, hard clip (saturation)
    response = np.clip(exposed, 0, 1) ** (1 / 2.0)
    image = (response * 255.0).astype(np.float32)
    image = cv2.GaussianBlur(image, (0, 0), look.blur_px)
    sigma = np.sqrt(look.read_noise**2 + look.shot_noise * 255.0 * np.clip(image, 0, 255) / 10.0)
    image = image + sigma * rng.standard_normal(image.shape).astype(np.float32)
    out = np.clip(np.round(image), 0, 255).astype(np.uint8)
    if look.jpeg_quality is not None:
        ok, data = cv2.imencode(
            ".jpg", out[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, look.jpeg_quality]
        )
        out = cv2.imdecode(data, cv2.IMREAD_COLOR)[:, :, ::-1].copy()
    return out
